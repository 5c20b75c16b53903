# server: mps-server, the only layer that speaks HTTP (cpp-httplib), on the jobs layer.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)  # no CMake config in 0.11

# server layer: HTTP routing (the only httplib.h includer) and a small client for tests.
add_library(mps_http STATIC http_server.cpp)
target_include_directories(mps_http PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mps_http PUBLIC mps_jobs PRIVATE PkgConfig::HTTPLIB)

add_executable(mps-server main.cpp)
target_compile_definitions(mps-server PRIVATE MPS_VERSION="${PROJECT_VERSION}")
target_link_libraries(mps-server PRIVATE mps_http)

# The load tool of docs/reliability.md.
add_executable(mps-bench bench.cpp)
target_link_libraries(mps-bench PRIVATE mps_http)
