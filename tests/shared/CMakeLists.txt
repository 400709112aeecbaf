softgait_add_test(test_geometry SOURCES test_geometry.cpp LIBS softgait::bundle)
softgait_add_test(test_formats SOURCES test_formats.cpp LIBS softgait::bundle)
softgait_add_test(test_bundle SOURCES test_bundle.cpp LIBS softgait::bundle)
softgait_add_test(test_render SOURCES test_render.cpp LIBS softgait::render softgait_stb Threads::Threads)
