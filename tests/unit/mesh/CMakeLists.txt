handcast_unit_test(mesh DEPS handcast_mesh)
