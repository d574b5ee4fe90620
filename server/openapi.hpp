// The OpenAPI document (api/openapi.yaml), embedded at build time so that nothing is read
// from the source tree at run time.
#pragma once

#include <string>

namespace tubeguard::server {
const std::string& openapi_yaml();
}
