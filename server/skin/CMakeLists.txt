handcast_module(skin SOURCES dual_quaternion.cpp skinning_job.cpp DEPS handcast_core glm::glm)
target_compile_options(handcast_skin PRIVATE -O3)
