find_package(Catch2 2 REQUIRED)
include(Catch)
add_executable(mps_tests
  test_main.cpp
  test_kernels.cpp
  test_frames.cpp
  test_params.cpp
  test_engine.cpp
  test_engine_flows.cpp
  test_engine_options.cpp
  test_mps_run.cpp
  test_checkpoint.cpp
  test_physics.cpp
  test_limits.cpp
)
target_link_libraries(mps_tests PRIVATE mps_jobs Catch2::Catch2)
target_compile_definitions(mps_tests PRIVATE
  MPS_VALIDATION_DIR="${CMAKE_SOURCE_DIR}/web/data"
  MPS_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
catch_discover_tests(mps_tests)

# The job service's tests (store, queue, HTTP): their own executable, defined beside.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/server_tests.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/server_tests.cmake)
endif()

# The viewer's tests in headless chromium (playwright-core), when chromium and npm exist.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/browser_tests.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/browser_tests.cmake)
endif()

# The code's style: clang-format, the line limit and every file's opening comment.
find_program(MPS_CLANG_FORMAT clang-format)
if(MPS_CLANG_FORMAT)
  add_test(NAME style COMMAND ${CMAKE_SOURCE_DIR}/scripts/check_style.sh)
else()
  message(STATUS "style test: skipped (no clang-format)")
endif()
