cmake_minimum_required(VERSION 3.25)
project(voxdag VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(VOXDAG_BUILD_TESTS "Build the test suite" ON)
option(VOXDAG_BUILD_BENCH "Build the benchmark programs" ON)
option(VOXDAG_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# The Python module (python/): ON when pybind11, the Python headers and numpy are found.
option(VOXDAG_PYTHON "Build the Python module (pybind11) when its packages are found" ON)

# popcount is on every query path; x86-64-v2 (2009 and later CPUs) has the instruction, the
# baseline does not and falls back to a libgcc call.
option(VOXDAG_X86_64_V2 "Compile for x86-64-v2 (POPCNT, SSE4.2)" ON)
if(VOXDAG_X86_64_V2 AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_compile_options(-march=x86-64-v2)
endif()

if(VOXDAG_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()
# libFuzzer targets under fuzz/ (clang-19 only; scripts/fuzz.sh configures and runs them).
option(VOXDAG_FUZZ "Build the libFuzzer targets (clang) with ASan+UBSan coverage instrumentation" OFF)
if(VOXDAG_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(tl-expected REQUIRED)
find_package(tsl-robin-map REQUIRED)
find_package(TBB REQUIRED)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
pkg_check_modules(PNG REQUIRED IMPORTED_TARGET libpng)

# The library: each module lists its own sources in src/<module>/sources.cmake.
add_library(voxdag)
add_library(voxdag::voxdag ALIAS voxdag)
set(VOXDAG_MODULES core import voxelize dag color format scene render CACHE STRING
  "Library modules to compile (developers may build a subset while another module is mid-edit)")
foreach(module ${VOXDAG_MODULES})
  include(src/${module}/sources.cmake)
endforeach()
# The browser viewer (src/web/) sits on scene and render; it is not in VOXDAG_MODULES so that
# build folders configured before it existed pick it up.
if("scene" IN_LIST VOXDAG_MODULES AND "render" IN_LIST VOXDAG_MODULES)
  include(src/web/sources.cmake)
endif()
# The MPI engine (build --mpi): ON when MPI is found (Debian: libopenmpi-dev, openmpi-bin).
option(VOXDAG_MPI "Build the MPI engine of partitioned builds when MPI is found" ON)
if(VOXDAG_MPI)
  find_package(MPI COMPONENTS CXX QUIET)
  if(MPI_CXX_FOUND)
    include(src/mpi/sources.cmake)
  endif()
endif()
target_include_directories(voxdag
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_options(voxdag PRIVATE -Wall -Wextra -Wpedantic)
# Position-independent, so that the static library also links into the Python extension;
# without semantic interposition, so that -fPIC keeps inlining and direct calls between the
# library's own functions (the code of the CLI and benchmarks stays what it was without -fPIC).
set_target_properties(voxdag PROPERTIES POSITION_INDEPENDENT_CODE ON)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(voxdag PRIVATE -fno-semantic-interposition)
endif()
target_link_libraries(voxdag
  PUBLIC tl::expected fmt::fmt
  PRIVATE spdlog::spdlog nlohmann_json::nlohmann_json tsl::robin_map TBB::tbb PkgConfig::XXHASH
          PkgConfig::PNG)

add_subdirectory(tools/voxdag)
if(VOXDAG_FUZZ)
  add_subdirectory(fuzz)
endif()
if(VOXDAG_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(VOXDAG_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(VOXDAG_PYTHON)
  add_subdirectory(python)  # after enable_testing(): registers the pytest suite with ctest
endif()

# Install and package config: find_package(voxdag) gives voxdag::voxdag.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS voxdag EXPORT voxdagTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/voxdag DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT voxdagTargets NAMESPACE voxdag:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/voxdag)
configure_package_config_file(cmake/voxdagConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/voxdagConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/voxdag)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/voxdagConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/voxdagConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/voxdagConfigVersion.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/voxdag)
