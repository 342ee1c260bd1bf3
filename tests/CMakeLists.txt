find_package(GTest REQUIRED)
find_package(rapidcheck REQUIRED)
include(GoogleTest)

# voxdag_test(NAME SOURCES...): one gtest executable; each test case becomes a ctest test.
function(voxdag_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE voxdag::voxdag GTest::gtest_main rapidcheck
                                        nlohmann_json::nlohmann_json fmt::fmt)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR}/src)
  target_compile_definitions(${name} PRIVATE
    VOXDAG_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data"
    VOXDAG_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
    VOXDAG_CLI="$<TARGET_FILE:voxdag_cli>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

foreach(module core dag color import voxelize format cli render robustness docs scene web install)
  include(${module}/tests.cmake)
endforeach()
