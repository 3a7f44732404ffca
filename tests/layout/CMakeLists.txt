# The dependency rules (cmake/JetswarmLayers.cmake) hold for this tree, or it would not have configured;
# this shows they would catch a forbidden link made through another library.
add_test(NAME layout_rules_refuse_a_forbidden_link_through_another_library
         COMMAND ${CMAKE_COMMAND} -S ${CMAKE_CURRENT_SOURCE_DIR}/forbidden -B ${CMAKE_CURRENT_BINARY_DIR}/forbidden
                 -DJETSWARM_SOURCE_DIR=${PROJECT_SOURCE_DIR})
set_tests_properties(layout_rules_refuse_a_forbidden_link_through_another_library PROPERTIES
  PASS_REGULAR_EXPRESSION "jetswarm_control may not link jetswarm_bus: jetswarm_control -> helper -> jetswarm_bus"
  TIMEOUT 60)
