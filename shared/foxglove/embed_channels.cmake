# cmake -DTABLE=channels.json -DSCHEMAS=schemas -DOUTPUT=channels.cpp -P embed_channels.cmake
# Writes jetswarm::foxglove::channels() from the one table (channels.json), each row with the text of
# schemas/<schema>.json, so no program reads a schema file at run time.
file(READ "${TABLE}" table)
string(JSON n LENGTH "${table}" channels)
math(EXPR last "${n} - 1")
set(defs "")
set(rows "")
foreach(i RANGE ${last})
  string(JSON topic GET "${table}" channels ${i} topic)
  string(JSON schema GET "${table}" channels ${i} schema)
  file(READ "${SCHEMAS}/${schema}.json" hex HEX)
  string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," bytes "${hex}")
  string(REGEX REPLACE "((0x..,){16})" "\\1\n    " bytes "${bytes}")
  string(APPEND defs "const char kSchema${i}[] = {\n    ${bytes}0x00};\n")
  string(APPEND rows "    {\"${topic}\", \"${schema}\", {kSchema${i}, sizeof kSchema${i} - 1}},\n")
endforeach()
file(WRITE "${OUTPUT}.tmp"
  "// Generated from shared/foxglove/channels.json and schemas/ by shared/foxglove/embed_channels.cmake; do not edit.\n"
  "#include <array>\n\n#include \"jetswarm/foxglove/convert.hpp\"\n\n"
  "namespace jetswarm::foxglove {\nnamespace {\n${defs}\n"
  "const std::array<Channel, ${n}> kChannels{{\n${rows}}};\n}  // namespace\n\n"
  "std::span<const Channel> channels() { return kChannels; }\n\n}  // namespace jetswarm::foxglove\n")
file(COPY_FILE "${OUTPUT}.tmp" "${OUTPUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUTPUT}.tmp")
