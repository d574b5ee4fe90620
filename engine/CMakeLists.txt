# The mathematics: pure and deterministic (no I/O, no threads, no clocks).

# The KKT solver Ipopt calls through its MA27 interface: the kernel (kkt/ldl.hpp) and the
# adapter (kkt/ma27.hpp).
find_path(CAMD_INCLUDE_DIR camd.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CAMD_LIBRARY camd REQUIRED)
add_library(kkt STATIC kkt/ldl.cpp kkt/ma27.cpp)
target_include_directories(kkt PUBLIC ${PROJECT_SOURCE_DIR} PRIVATE ${CAMD_INCLUDE_DIR})
target_link_libraries(kkt PUBLIC PkgConfig::IPOPT PRIVATE Eigen3::Eigen ${CAMD_LIBRARY})
add_library(tubeguard::kkt ALIAS kkt)

# The stage-wise interior-point method beside Ipopt (ipm/ipm.hpp), on engine/kkt's kernel.
add_library(ipm STATIC ipm/ipm.cpp ipm/kkt_system.cpp ipm/ldl_plan.cpp)
target_include_directories(ipm PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ipm PRIVATE kkt)
add_library(tubeguard::ipm ALIAS ipm)

add_library(engine STATIC
  attack.cpp
  channel.cpp
  checkpoint.cpp
  controller.cpp
  detector.cpp
  ipopt_mirror.cpp
  model.cpp
  model_plant.cpp
  model_check.cpp
  nlp.cpp
  noise.cpp
  output_box.cpp
  session.cpp
  session_checkpoint.cpp
  steady_state.cpp
  tube.cpp)
target_include_directories(engine PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(engine PUBLIC Eigen3::Eigen PRIVATE PkgConfig::IPOPT kkt ipm)

add_library(engine_all INTERFACE)
target_link_libraries(engine_all INTERFACE engine ipm kkt Eigen3::Eigen PkgConfig::IPOPT)
add_library(tubeguard::engine ALIAS engine_all)

# The expression language of model documents: parser, graph, tape and its derivatives
# (expr/expr.hpp). Without contraction into fused multiply-adds, so that a tape computes the
# operations its text says, rounded one by one, whatever the target.
add_library(expr STATIC expr/graph.cpp expr/parse.cpp expr/tape.cpp)
target_include_directories(expr PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(expr PRIVATE -ffp-contract=off)
target_link_libraries(engine PUBLIC expr)
