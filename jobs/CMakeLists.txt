# jobs: parameters (json_codec.cpp is the only translation unit that includes nlohmann/json),
# running a simulation into a folder, output formats, validation data, the job queue and
# the SQLite store (store.cpp is the only one that includes sqlite3.h). No HTTP here.
find_package(SQLite3 REQUIRED)
add_library(mps_jobs STATIC
  json_codec.cpp
  presets.cpp
  suggest.cpp
  study.cpp
  files.cpp
  mpsf.cpp
  vtk.cpp
  stats_csv.cpp
  run_folder.cpp
  runner.cpp
  checkpoint.cpp
  slurm.cpp
  validation_data.cpp
  store.cpp
  store_reads.cpp
  queue.cpp
  storage.cpp
  stats_stream.cpp
  tar.cpp
  archive.cpp
  thread_policy.cpp
)
target_include_directories(mps_jobs PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(mps_jobs PUBLIC mps_engine Threads::Threads
                      PRIVATE nlohmann_json::nlohmann_json SQLite::SQLite3)
