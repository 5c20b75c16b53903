# jobs: parameters (the only place nlohmann/json is included: params.cpp), running a
# simulation into a folder, output formats. Later: the queue and the SQLite store.
add_library(mps_jobs STATIC
  params.cpp
  frames.cpp
  runner.cpp
  validation_data.cpp
)
target_include_directories(mps_jobs PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mps_jobs PUBLIC mps_engine PRIVATE nlohmann_json::nlohmann_json)
