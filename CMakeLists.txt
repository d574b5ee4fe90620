cmake_minimum_required(VERSION 3.24)
project(tubeguard VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
# Installed, and packaged, where Debian puts packaged programs (deploy/).
if(CMAKE_INSTALL_PREFIX_INITIALIZED_TO_DEFAULT)
  set(CMAKE_INSTALL_PREFIX /usr CACHE PATH "Install prefix" FORCE)
endif()

option(TUBEGUARD_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TUBEGUARD_TSAN "Build with ThreadSanitizer (the server and its tests; clang)" OFF)
option(TUBEGUARD_BUILD_TESTS "Build the tests" ON)
option(TUBEGUARD_BUILD_BENCH "Build the benchmarks" ON)
# libFuzzer targets (tests/fuzz); clang only. Every library gets coverage instrumentation, so
# the fuzzers see inside the code they drive. With TUBEGUARD_SANITIZE too, one build holds the
# sanitized tests and the fuzz targets (deploy/test.sh): the libraries are compiled once.
option(TUBEGUARD_FUZZ "Build the fuzz targets (clang, libFuzzer, ASan, UBSan)" OFF)

add_compile_options(-Wall -Wextra -Wpedantic)
if(TUBEGUARD_SANITIZE AND NOT TUBEGUARD_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(TUBEGUARD_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
if(TUBEGUARD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TUBEGUARD_FUZZ needs clang: configure with CC=clang CXX=clang++")
  endif()
  # Not vptr: under clang it calls the control block of Asio's strand_impl shared_ptr invalid
  # when a failed accept (EMFILE) drops its peer socket, where ASan sees no bad access and gcc's
  # vptr check, in the normal sanitizer build of earlier releases, saw nothing.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize=vptr
    -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
# engine/ipopt_mirror.{hpp,cpp} repeats what this Ipopt derives when it builds its algorithm
# objects, so that a solve reuses them only where a build would give the same bytes. Another
# version may derive otherwise: read the mirror against its sources before changing this.
set(TUBEGUARD_IPOPT_VERSION 3.11.9)
if(NOT IPOPT_VERSION VERSION_EQUAL TUBEGUARD_IPOPT_VERSION)
  message(FATAL_ERROR "Ipopt ${IPOPT_VERSION} found, but engine/ipopt_mirror.hpp mirrors Ipopt "
    "${TUBEGUARD_IPOPT_VERSION}'s internals: check the mirror against the new version's sources, "
    "then set TUBEGUARD_IPOPT_VERSION in CMakeLists.txt.")
endif()

# Ipopt's headers warn under -Wextra; they are a system dependency, so treat them as such.
get_target_property(_ipopt_inc PkgConfig::IPOPT INTERFACE_INCLUDE_DIRECTORIES)
set_target_properties(PkgConfig::IPOPT PROPERTIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${_ipopt_inc}")

add_subdirectory(engine)
add_subdirectory(api)
add_subdirectory(campaign)
add_subdirectory(render)
add_subdirectory(report)
add_subdirectory(server)
add_subdirectory(app)
# Install rules, man page, Debian package and systemd unit.
add_subdirectory(deploy)

if(TUBEGUARD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TUBEGUARD_FUZZ)
  enable_testing()
  add_subdirectory(tests/fuzz)
endif()
