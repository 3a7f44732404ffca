# tests/dashboard: the server's logic (validation, access, coalescing, confirmation), its HTTP surface
# on a real loopback server, and the page in a real browser against the whole system.
if(NOT TARGET jetswarm_dashboard)
  return()
endif()
find_package(nlohmann_json REQUIRED)

add_jetswarm_test(test_dashboard SOURCES test_dashboard.cpp LIBS jetswarm::dashboard nlohmann_json::nlohmann_json)
add_jetswarm_test(test_dashboard_http SOURCES test_http.cpp
                  LIBS jetswarm::dashboard nlohmann_json::nlohmann_json PkgConfig::HTTPLIB TIMEOUT 120)
