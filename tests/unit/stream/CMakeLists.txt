handcast_unit_test(stream DEPS handcast_stream)
