# btf-server on Mesa lavapipe (Vulkan on the CPU): any machine with a container engine.
#   docker build -f docker/Dockerfile -t btf-server .        (from the checkout's root; docker/README.md)
# Everything that is installed comes from scripts/install-deps.sh, the project's one list of packages.
FROM debian:12

COPY scripts/install-deps.sh /usr/local/share/btf/install-deps.sh
RUN /usr/local/share/btf/install-deps.sh && rm -rf /var/lib/apt/lists/*

COPY . /usr/src/btf
RUN cmake -S /usr/src/btf -B /tmp/btf-build -G Ninja -DBTF_BUILD_TESTS=OFF \
 && cmake --build /tmp/btf-build \
 && find /tmp/btf-build/cli /tmp/btf-build/server /tmp/btf-build/client -maxdepth 1 -type f -name 'btf-*' -perm -u+x \
         -exec install -m 0755 -t /usr/local/bin {} + \
 && install -m 0755 /usr/src/btf/scripts/btf-slurm-fit /usr/src/btf/scripts/btf-k8s-manifests /usr/local/bin/ \
 && rm -rf /tmp/btf-build

# A user of its own (uid 10001, as the Kubernetes manifests expect); its state is a volume.
RUN groupadd --system --gid 10001 btf \
 && useradd --system --uid 10001 --gid btf --home-dir /var/lib/btf --no-create-home --shell /usr/sbin/nologin btf \
 && install -d -o btf -g btf -m 0750 /var/lib/btf
USER 10001:10001
WORKDIR /var/lib/btf
VOLUME /var/lib/btf
ENV BTF_CACHE_DIR=/var/lib/btf/cache

EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
  CMD ["python3", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8080/health', timeout=4).status != 200)"]
STOPSIGNAL SIGTERM
# Any other command of the image runs in its place: docker run ... btf-server-image btf-fit --help
CMD ["btf-server", "--data-dir", "/var/lib/btf", "--listen", "0.0.0.0:8080"]
