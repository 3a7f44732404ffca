# cmake -DINPUT=jetswarm.bfbs -DOUTPUT=binary_schema.cpp -P embed_schema.cmake
# Writes jetswarm::record::binary_schema() returning the bytes of INPUT, so swarm-record needs no
# schema file at run time.
file(READ "${INPUT}" hex HEX)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," bytes "${hex}")
string(REGEX REPLACE "((0x..,){16})" "\\1\n    " bytes "${bytes}")
file(WRITE "${OUTPUT}.tmp"
  "// Generated from ${INPUT} by broker/record/embed_schema.cmake; do not edit.\n"
  "#include <cstdint>\n#include <span>\n\n"
  "#include \"jetswarm/record/recorder.hpp\"\n\n"
  "namespace jetswarm::record {\nnamespace {\nalignas(8) const std::uint8_t kBinarySchema[] = {\n    ${bytes}\n};\n}  // namespace\n\n"
  "std::span<const std::uint8_t> binary_schema() { return kBinarySchema; }\n\n}  // namespace jetswarm::record\n")
file(COPY_FILE "${OUTPUT}.tmp" "${OUTPUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUTPUT}.tmp")
