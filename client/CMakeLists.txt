# btf-client, the thin client: the job commands that talk to btf-server (jobs/) and the viewer and
# headless renderer (viewer/). It links none of the fitter: only btf_model_io (the model file) and
# what each part needs.
add_subdirectory(jobs)
add_subdirectory(viewer)

add_executable(btf-client btf-client.cpp)
target_link_libraries(btf-client PRIVATE btf_client_jobs btf_client_viewer btf_base btf_warnings)
