cmake_minimum_required(VERSION 3.25)
project(virtual_endoscopy VERSION 0.1.0 LANGUAGES CXX)

# Release unless the caller says otherwise: the tools are benchmarked.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(VE_WERROR "Treat warnings as errors" ON)
option(VE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(VE_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
option(VE_BENCHMARKS "Build the Google Benchmark kernels" ON)

add_compile_options(-Wall -Wextra)

# The renderer's inner loops are chains of multiply-adds and float<->int conversions. x86-64-v3 (AVX2, FMA, BMI2:
# every x86-64 CPU since about 2015) makes a wall frame 15 % fewer instructions and 4-7 % less CPU time here (README,
# "Building"). The tools are built on the machine that runs them (`make`), so "auto" uses it when this machine runs
# code built for it; "baseline" keeps the compiler's default; anything else is passed to -march as it is.
set(VE_ARCH "auto" CACHE STRING "auto, baseline, or a -march value (x86-64-v3, native, ...)")
if(VE_ARCH STREQUAL "auto")
  include(CheckCXXSourceRuns)
  set(CMAKE_REQUIRED_FLAGS -march=x86-64-v3)
  # Built with the flag and run: a CPU without these features fails the check (or dies of SIGILL), never the build.
  check_cxx_source_runs([=[
    int main() {
      __builtin_cpu_init();
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi2") ? 0 : 1;
    }]=] VE_CPU_RUNS_X86_64_V3)
  unset(CMAKE_REQUIRED_FLAGS)
  if(VE_CPU_RUNS_X86_64_V3)
    add_compile_options(-march=x86-64-v3)
  endif()
elseif(NOT VE_ARCH STREQUAL "baseline")
  add_compile_options(-march=${VE_ARCH})
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # Without AVX, GCC notes that the footprint's 32-byte vector lambdas would pass vectors differently from AVX code;
  # they never cross a translation unit, so the note (an error under -Werror) says nothing here.
  add_compile_options(-Wno-psabi)
endif()
# Link only the shared libraries a binary uses: OpenImageIO pulls in a large dependency tree whose relocation costs
# every process a noticeable start-up time, and most tests and tools never touch images.
add_link_options(-Wl,--as-needed)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 reports std::string concatenation as overlapping memcpy at -O2 (GCC bug 105329, a false positive).
  add_compile_options(-Wno-restrict)
endif()
if(VE_WERROR)
  add_compile_options(-Werror)
endif()
if(VE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(VE_FUZZ)
  # UBSan findings must stop the run, or the fuzzer would report them and go on as if nothing happened.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
# Debian 12's OpenImageIO CMake target names a missing OpenCV include dir; pkg-config works (see README).
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(ZLIB REQUIRED)
# Whole-buffer gzip decompression, 3 to 5 times faster than zlib, for voxel data whose size the header gives
# (lib/io/gzip.h); zlib stays for streams and for diagnosing bad data.
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
find_package(Threads REQUIRED)
find_package(GTest REQUIRED)

# GDCM's own CMake config drags in VTK modules; its three core libraries are all we need.
find_path(GDCM_INCLUDE_DIR gdcmImageReader.h PATH_SUFFIXES gdcm-3.0 REQUIRED)
find_library(GDCM_MSFF gdcmMSFF REQUIRED)
find_library(GDCM_DSED gdcmDSED REQUIRED)
find_library(GDCM_COMMON gdcmCommon REQUIRED)

# lib/ holds one folder per pipeline stage; a stage may use only the stages it names here, so that the
# dependencies run one way (lib/README.md). lib/stage_order.cmake refuses, at configure time and again as a test,
# any #include that runs against this table, and each stage's library links only these.
set(VE_STAGES core io segment scene octree path render compare)
set(VE_STAGE_DEPS_core "")
set(VE_STAGE_DEPS_io core)
set(VE_STAGE_DEPS_segment core io)
set(VE_STAGE_DEPS_scene core io segment)
set(VE_STAGE_DEPS_octree core io)
set(VE_STAGE_DEPS_path core io segment)
set(VE_STAGE_DEPS_render core io octree path)
set(VE_STAGE_DEPS_compare core io)
set(VE_STAGE_TABLE "")
foreach(stage ${VE_STAGES})
  string(REPLACE ";" "," deps "${VE_STAGE_DEPS_${stage}}")
  list(APPEND VE_STAGE_TABLE "${stage}=${deps}")
endforeach()
string(REPLACE ";" " " VE_STAGE_TABLE_ARG "${VE_STAGE_TABLE}")
execute_process(COMMAND ${CMAKE_COMMAND} -DLIB_DIR=${CMAKE_SOURCE_DIR}/lib "-DSTAGES=${VE_STAGE_TABLE_ARG}"
                        -P ${CMAKE_SOURCE_DIR}/lib/stage_order.cmake
                RESULT_VARIABLE VE_STAGE_CHECK)
if(NOT VE_STAGE_CHECK EQUAL 0)
  message(FATAL_ERROR "lib/: an include runs against the stage order (above)")
endif()

# One concept a file: every lib/STAGE/*.cpp that is not a test, benchmark or fuzz target belongs to the stage.
foreach(stage ${VE_STAGES})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/lib/${stage}/*.cpp)
  list(FILTER sources EXCLUDE REGEX "_(test|bench|fuzz)\\.cpp$")
  add_library(ve_${stage} STATIC ${sources})
  target_include_directories(ve_${stage} PUBLIC ${CMAKE_SOURCE_DIR}/lib)
  target_compile_definitions(ve_${stage} PUBLIC VE_VERSION="${PROJECT_VERSION}")
  set(links nlohmann_json::nlohmann_json Threads::Threads)
  foreach(dep ${VE_STAGE_DEPS_${stage}})
    list(APPEND links ve_${dep})
  endforeach()
  target_link_libraries(ve_${stage} PUBLIC ${links})
endforeach()
target_link_libraries(ve_core PUBLIC ZLIB::ZLIB)
target_link_libraries(ve_octree PRIVATE PkgConfig::DEFLATE)
target_link_libraries(ve_io PRIVATE PkgConfig::OIIO PkgConfig::DEFLATE ${GDCM_MSFF} ${GDCM_DSED} ${GDCM_COMMON})
target_include_directories(ve_io SYSTEM PRIVATE ${GDCM_INCLUDE_DIR})
target_link_libraries(ve_compare PRIVATE PkgConfig::OIIO)
# Everything, for the tools and the cross-stage tests in tools/.
add_library(velib INTERFACE)
foreach(stage ${VE_STAGES})
  target_link_libraries(velib INTERFACE ve_${stage})
endforeach()

file(GLOB VE_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*.cpp)
list(FILTER VE_TOOL_SOURCES EXCLUDE REGEX "_(test|bench|fuzz)\\.cpp$")
foreach(src ${VE_TOOL_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  string(REPLACE "_" "-" exe ${name})
  # A tool with many subcommands keeps them in tools/NAME/*.cpp beside its main file.
  file(GLOB parts CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/${name}/*.cpp)
  add_executable(${exe} ${src} ${parts})
  target_include_directories(${exe} PRIVATE ${CMAKE_SOURCE_DIR}/tools)
  target_link_libraries(${exe} PRIVATE velib CLI11::CLI11 PkgConfig::OIIO)
  set_target_properties(${exe} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
  list(APPEND VE_TOOL_TARGETS ${exe})
endforeach()

enable_testing()
include(GoogleTest)
# A test links only its own stage (and so the stages below it); the tools' tests link everything.
set(VE_TEST_SOURCES "")
foreach(stage ${VE_STAGES})
  file(GLOB tests CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/lib/${stage}/*_test.cpp)
  foreach(src ${tests})
    list(APPEND VE_TEST_SOURCES ${src})
    set_source_files_properties(${src} PROPERTIES VE_STAGE ve_${stage})
  endforeach()
endforeach()
file(GLOB tool_tests CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*_test.cpp)
foreach(src ${tool_tests})
  list(APPEND VE_TEST_SOURCES ${src})
  set_source_files_properties(${src} PROPERTIES VE_STAGE velib)
endforeach()
foreach(src ${VE_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  get_source_file_property(stage_lib ${src} VE_STAGE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE ${stage_lib} GTest::gtest GTest::gtest_main PkgConfig::OIIO)
  target_include_directories(${name} SYSTEM PRIVATE ${GDCM_INCLUDE_DIR})
  target_compile_definitions(${name} PRIVATE VE_TESTDATA_DIR="${CMAKE_SOURCE_DIR}/testdata"
                                             VE_TOOLS_DIR="${CMAKE_BINARY_DIR}/bin"
                                             VE_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  if(VE_TOOL_TARGETS)
    add_dependencies(${name} ${VE_TOOL_TARGETS})
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()
# The stage order, as a test too: an include added after configuring fails here.
add_test(NAME stage_order
         COMMAND ${CMAKE_COMMAND} -DLIB_DIR=${CMAKE_SOURCE_DIR}/lib "-DSTAGES=${VE_STAGE_TABLE_ARG}"
                 -P ${CMAKE_SOURCE_DIR}/lib/stage_order.cmake)

if(VE_BENCHMARKS)
  find_package(benchmark REQUIRED)
  file(GLOB VE_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/lib/*/*_bench.cpp)
  if(VE_BENCH_SOURCES)
    add_executable(ve_bench ${VE_BENCH_SOURCES})
    target_link_libraries(ve_bench PRIVATE velib benchmark::benchmark benchmark::benchmark_main)
    target_compile_definitions(ve_bench PRIVATE VE_TESTDATA_DIR="${CMAKE_SOURCE_DIR}/testdata")
    # Drop shared libraries no kernel uses (OpenImageIO's dependencies use instructions valgrind cannot run), so
    # that `valgrind --tool=callgrind build/bin/ve_bench` counts instructions repeatably.
    target_link_options(ve_bench PRIVATE -Wl,--as-needed)
    set_target_properties(ve_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
  endif()
endif()

if(VE_FUZZ)
  file(GLOB VE_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/lib/*/*_fuzz.cpp)
  foreach(src ${VE_FUZZ_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE velib)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  endforeach()
endif()
