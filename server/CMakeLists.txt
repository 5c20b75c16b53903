# server: mps-server (HTTP with cpp-httplib) and the job service it runs on: the SQLite
# store, the job queue and the tar writer (jobs/ sources without HTTP, built here so
# that jobs/CMakeLists.txt stays the engine-side library).
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)  # no CMake config in 0.11
find_package(SQLite3 REQUIRED)

# jobs layer: store (the only sqlite3.h includer), queue, tar.
add_library(mps_service STATIC
  ${CMAKE_SOURCE_DIR}/jobs/store.cpp
  ${CMAKE_SOURCE_DIR}/jobs/queue.cpp
  ${CMAKE_SOURCE_DIR}/jobs/tar.cpp
)
target_include_directories(mps_service PUBLIC ${CMAKE_SOURCE_DIR}/jobs)
target_link_libraries(mps_service PUBLIC mps_jobs Threads::Threads PRIVATE SQLite::SQLite3)

# server layer: HTTP routing (the only httplib.h includer) and a small client for tests.
add_library(mps_http STATIC http_server.cpp)
target_include_directories(mps_http PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mps_http PUBLIC mps_service PRIVATE PkgConfig::HTTPLIB)

add_executable(mps-server main.cpp)
target_compile_definitions(mps-server PRIVATE MPS_VERSION="${PROJECT_VERSION}")
target_link_libraries(mps-server PRIVATE mps_http)

# The load tool of docs/reliability.md.
add_executable(mps-bench bench.cpp)
target_link_libraries(mps-bench PRIVATE mps_http)
