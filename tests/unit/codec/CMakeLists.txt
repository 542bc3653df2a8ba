# The round trips encode real deformed hand frames; the grid fixture reads Draco's own
# quantised integers (handcast_draco).
handcast_unit_test(codec DEPS handcast_codec handcast_deform handcast_rig handcast_draco)
