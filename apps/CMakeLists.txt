add_executable(mps-run mps_run.cpp)
target_link_libraries(mps-run PRIVATE mps_jobs)
