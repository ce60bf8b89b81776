// `--model-url`: a model straight from a server job (GET <server>/v1/jobs/{id}/model with a bearer
// token, proto/openapi.yaml), through the job commands' HTTP client and their server/token settings
// (client/jobs/http_client.h, client_config.h).
#pragma once

#include <string>

#include "model/model_file.h"

namespace btf::viewer {

// `url` is the model's URL (".../v1/jobs/ID/model") or the job's (".../v1/jobs/ID", "/model" is
// added); http only. `token` empty: no Authorization header. Reads and validates the model as
// read_model does. Throws btf::Error naming the URL and what went wrong (connection, HTTP status with
// the server's error message, a bad model).
ModelFile fetch_model(const std::string& url, const std::string& token);

// The bearer token for the server of `url`, found as the job commands find it: `token_file` where
// given, else $BTF_TOKEN, else the config file's token_file (client_config.h); empty when none.
std::string model_url_token(const std::string& url, const std::string& token_file);

}  // namespace btf::viewer
