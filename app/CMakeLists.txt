# The tubeguard executable and its subcommands (run, plot, campaign, serve), its help text (also
# the man page, deploy/) and the process-wide tuning of the solver stack.

# Linked into each executable that steps sessions, since its Ipopt timer definitions only take
# effect from the executable itself.
add_library(process_tuning OBJECT process_tuning.cpp)
target_include_directories(process_tuning PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(process_tuning PUBLIC PkgConfig::IPOPT)
# tcmalloc's per-thread caches in place of glibc's malloc: Ipopt allocates and frees its vectors
# and caches at every iteration, and malloc/free were a fifth of a step's instructions. Not under
# the sanitizers, which bring their own allocator. --no-as-needed: nothing names tcmalloc, it is
# linked for the malloc it interposes.
if(NOT TUBEGUARD_SANITIZE AND NOT TUBEGUARD_TSAN AND NOT TUBEGUARD_FUZZ)
  pkg_check_modules(TCMALLOC REQUIRED IMPORTED_TARGET libtcmalloc_minimal)
  target_link_libraries(process_tuning PUBLIC -Wl,--no-as-needed PkgConfig::TCMALLOC
    -Wl,--as-needed)
  # process_tuning.cpp's operator new, which calls tcmalloc's own (and its test, which checks it).
  target_compile_definitions(process_tuning PUBLIC TUBEGUARD_TCMALLOC)
endif()

# `serve` options and configuration file, a library of its own for its tests.
add_library(serve_config STATIC serve_config.cpp)
target_link_libraries(serve_config PUBLIC server_lib)

# The help text is compiled in like the OpenAPI document.
configure_file(help.txt ${CMAKE_CURRENT_BINARY_DIR}/generated/help.txt @ONLY)
file(READ ${CMAKE_CURRENT_BINARY_DIR}/generated/help.txt TUBEGUARD_HELP)
configure_file(help.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/help.cpp @ONLY)

add_executable(tubeguard main.cpp run.cpp plot.cpp serve.cpp campaign.cpp progress.cpp options.cpp model_file.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/generated/help.cpp)
# `model`: the model checker.
target_sources(tubeguard PRIVATE model.cpp replay.cpp)
# `campaign` (and its Slurm shards) needs campaign_lib and report alone; `serve` the server.
target_link_libraries(tubeguard PRIVATE campaign_lib report serve_config server_lib process_tuning)
# At the top of the build folder (build/tubeguard), where scripts and the README look for it.
set_target_properties(tubeguard PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
