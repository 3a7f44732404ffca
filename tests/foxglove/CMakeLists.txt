# tests/foxglove: bus messages -> Foxglove channels (jetswarm::foxglove), the schemas checked in against
# @foxglove/schemas (tests/record's node tree has the package).
find_package(nlohmann_json REQUIRED)
add_jetswarm_test(test_foxglove SOURCES test_convert.cpp LIBS jetswarm::foxglove jetswarm::bus jetswarm::mcap jetswarm::test_support nlohmann_json::nlohmann_json)
