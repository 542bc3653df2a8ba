find_package(benchmark REQUIRED)

# One benchmark program per stage; scripts/bench.sh runs them all with repetitions and reports
# medians. Each sits beside a baseline measured in the same run.
function(handcast_benchmark name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARGN} benchmark::benchmark handcast_warnings)
  target_compile_definitions(${name} PRIVATE HANDCAST_SOURCE_DIR="${HANDCAST_SOURCE_DIR}")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
endfunction()

handcast_benchmark(bench_skinning handcast_pose handcast_skin)
handcast_benchmark(bench_pose handcast_pose)
handcast_benchmark(bench_weights handcast_weights handcast_pose)
handcast_benchmark(bench_subdiv handcast_subdiv handcast_rig)
handcast_benchmark(bench_wrinkle handcast_wrinkle handcast_weights handcast_pose handcast_skin)
handcast_benchmark(bench_pipeline handcast_deform)
handcast_benchmark(bench_codec handcast_codec handcast_deform)
handcast_benchmark(bench_variants handcast_stream)
handcast_benchmark(bench_tls OpenSSL::SSL)
