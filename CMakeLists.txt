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

# A shared-library build (-DBUILD_SHARED_LIBS=ON or -DVOXDAG_SHARED=ON): every component below
# becomes a .so; the suite, the CLI and the Python module link them the same way.
option(VOXDAG_SHARED "Build the library components as shared libraries" ${BUILD_SHARED_LIBS})
set(BUILD_SHARED_LIBS ${VOXDAG_SHARED})

# The library, in components (docs/layout.md, README "The library"): each voxdag_<name> target is
# exported as voxdag::<name>, lists its sources in src/<module>/sources.cmake and links only what
# it needs. core, format and query need no codec or mesh library.
#   voxdag_core         src/core, src/dag, src/color (stream, registry, raw vbr bc1 palette block)
#   voxdag_png          src/png: PNG encoding and PNG files (libpng), the one PNG writer
#   voxdag_format       src/format (.vdag read/write)
#   voxdag_query        Scene (open, query, recode), batch lookups, inspect (src/scene)
#   voxdag_image_codec  src/color/image: png webp avif jxl jpeg (register_image_codec)
#   voxdag_import       src/import: .vox .ply .binvox, meshes (assimp, meshoptimizer), writers
#   voxdag_voxelize     src/voxelize: the surface voxelizer
#   voxdag_build        the build pipeline (src/scene: build_from_file, build_contents, demo)
#   voxdag_render       src/render: the CPU ray caster, cameras, render results as PNG
#   voxdag_web          src/web: the browser viewer and its HTTP server
# voxdag (voxdag::voxdag) is all of them, with every codec registered.
function(voxdag_component name)
  add_library(voxdag_${name})
  add_library(voxdag::${name} ALIAS voxdag_${name})
  # No <target>_EXPORTS define in shared builds (nothing reads it): the objects are compiled with
  # the same command lines as the static ones, so the compiler cache serves both.
  set_target_properties(voxdag_${name} PROPERTIES EXPORT_NAME ${name} OUTPUT_NAME voxdag_${name}
                                                  DEFINE_SYMBOL "")
  target_include_directories(voxdag_${name}
    PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_compile_options(voxdag_${name} PRIVATE -Wall -Wextra -Wpedantic)
  # Position-independent, so that the static libraries also link into the Python extension;
  # without semantic interposition, so that -fPIC keeps inlining and direct calls between the
  # library's own functions (the code of the CLI and benchmarks stays what it was without -fPIC).
  set_target_properties(voxdag_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  # Shared builds: an installed component finds the components it needs beside itself.
  set_target_properties(voxdag_${name} PROPERTIES INSTALL_RPATH "$ORIGIN")
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(voxdag_${name} PRIVATE -fno-semantic-interposition)
  endif()
  target_link_libraries(voxdag_${name} PUBLIC tl::expected fmt::fmt)
  set_property(GLOBAL APPEND PROPERTY VOXDAG_COMPONENTS ${name})
endfunction()
# Header-only libraries used inside a component's sources: not part of its exported interface.
set(VOXDAG_HEADER_ONLY $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>
                       $<BUILD_INTERFACE:tsl::robin_map>)

foreach(component core png format query image_codec import voxelize build render web)
  voxdag_component(${component})
endforeach()
foreach(module core dag color color/image png format import voxelize scene render web)
  include(src/${module}/sources.cmake)
endforeach()
target_link_libraries(voxdag_core PRIVATE ${VOXDAG_HEADER_ONLY} TBB::tbb PkgConfig::XXHASH)
# The MPI engine of partitioned builds (build --mpi), part of voxdag::build: ON when MPI is found
# (Debian: libopenmpi-dev, openmpi-bin).
option(VOXDAG_MPI "Build the MPI engine of partitioned builds when MPI is found" ON)
if(VOXDAG_MPI)
  find_package(MPI COMPONENTS CXX QUIET)
  if(MPI_CXX_FOUND)
    include(src/mpi/sources.cmake)
  endif()
endif()

# The all-in-one: every component, and every codec registered before main() (src/all/all.cpp,
# kept in the link by the undefined anchor symbol).
add_library(voxdag src/all/all.cpp)
add_library(voxdag::voxdag ALIAS voxdag)
target_include_directories(voxdag PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
set_target_properties(voxdag PROPERTIES POSITION_INDEPENDENT_CODE ON INSTALL_RPATH "$ORIGIN")
get_property(VOXDAG_COMPONENT_LIST GLOBAL PROPERTY VOXDAG_COMPONENTS)
list(TRANSFORM VOXDAG_COMPONENT_LIST PREPEND voxdag_ OUTPUT_VARIABLE VOXDAG_COMPONENT_TARGETS)
target_link_libraries(voxdag PUBLIC ${VOXDAG_COMPONENT_TARGETS})
target_link_options(voxdag INTERFACE "LINKER:--undefined=voxdag_all_components")
if(VOXDAG_SHARED)
  # Nothing references libvoxdag.so (its registration runs when it is loaded), and a linker that
  # defaults to --as-needed (Debian's gcc does) would leave it out of the program: keep it needed.
  target_link_options(voxdag INTERFACE "LINKER:--no-as-needed")
endif()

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

# Install and package config: find_package(voxdag [COMPONENTS core format ...]) gives voxdag::voxdag
# and voxdag::<component>; the config looks for the dependencies of the components asked for only
# (cmake/voxdagConfig.cmake.in). tests/install runs a consumer against an installed tree.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
# The library, headers and package config form the install component "Development"
# (cmake --install build --component Development installs only them).
install(TARGETS voxdag ${VOXDAG_COMPONENT_TARGETS} EXPORT voxdagTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT Development
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT Development)
install(DIRECTORY include/voxdag DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT Development)
install(EXPORT voxdagTargets NAMESPACE voxdag:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/voxdag
  COMPONENT Development)
configure_package_config_file(cmake/voxdagConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/voxdagConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/voxdag)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/voxdagConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/voxdagConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/voxdagConfigVersion.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/voxdag
  COMPONENT Development)
