handcast_module(mesh SOURCES normals.cpp weld.cpp mesh_io.cpp DEPS handcast_core glm::glm)
