# Every third-party library, found once, each as one imported target. All are Debian bookworm
# packages (scripts/setup.sh installs them by name).
find_package(Threads REQUIRED)
find_package(glm REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TinyGLTF REQUIRED)
# COLLADA and FBX rigs (server/rig/assimp_loader.cpp), Debian libassimp-dev.
find_package(assimp 5 REQUIRED)
find_package(embree 3 REQUIRED)
find_package(spdlog REQUIRED)
# TLS on both ports and in the clients (Debian libssl-dev), through Boost.Asio's ssl streams.
find_package(OpenSSL 1.1.1 REQUIRED)
find_package(CLI11 QUIET)
if(NOT TARGET CLI11::CLI11)
  find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)
  add_library(CLI11::CLI11 INTERFACE IMPORTED)
  target_include_directories(CLI11::CLI11 INTERFACE ${CLI11_INCLUDE_DIR})
endif()
if(NOT TARGET glm::glm)
  add_library(glm::glm INTERFACE IMPORTED)
endif()
target_compile_definitions(glm::glm INTERFACE GLM_FORCE_XYZW_ONLY GLM_ENABLE_EXPERIMENTAL)

# OpenSubdiv: Debian's OpenSubdivTargets.cmake names libosdCPU.a, which the package does not
# ship, so find_package(OpenSubdiv) fails. Find the shared library and headers directly.
find_library(OSD_CPU_LIBRARY osdCPU)
find_path(OSD_INCLUDE_DIR opensubdiv/version.h)
if(OSD_CPU_LIBRARY AND OSD_INCLUDE_DIR)
  add_library(handcast_opensubdiv INTERFACE)
  target_link_libraries(handcast_opensubdiv INTERFACE ${OSD_CPU_LIBRARY})
  target_include_directories(handcast_opensubdiv SYSTEM INTERFACE ${OSD_INCLUDE_DIR})
endif()

# FLANN (header-only use needs lz4). Kept to one translation unit (see server/wrinkle).
find_path(FLANN_INCLUDE_DIR flann/flann.hpp)
find_library(LZ4_LIBRARY lz4)
if(FLANN_INCLUDE_DIR AND LZ4_LIBRARY)
  add_library(handcast_flann INTERFACE)
  target_include_directories(handcast_flann SYSTEM INTERFACE ${FLANN_INCLUDE_DIR})
  target_link_libraries(handcast_flann INTERFACE ${LZ4_LIBRARY})
endif()

find_package(draco QUIET)
# meshoptimizer's vertex codec (Debian libmeshoptimizer-dev 0.18) for the meshopt updates.
find_package(meshoptimizer REQUIRED)

# NATS C client (Debian libnats-dev) for the cluster roles. Its cnats-config.cmake names a
# static library the package does not ship (find_package(cnats) fails); pkg-config works.
find_package(PkgConfig REQUIRED)
pkg_check_modules(NATS REQUIRED IMPORTED_TARGET libnats)
