handcast_unit_test(source DEPS handcast_source)
