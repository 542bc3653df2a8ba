# Also run under ThreadSanitizer (label tsan; scripts/test.sh).
handcast_unit_test(net DEPS handcast_net DEFINITIONS BOOST_ASIO_NO_DEPRECATED LABELS tsan)
