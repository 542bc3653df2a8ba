handcast_unit_test(core DEPS handcast_core)
