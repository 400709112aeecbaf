# Tests of softgait::author. They link the library only (CGAL stays inside it).
softgait_add_test(test_import SOURCES test_import.cpp LIBS softgait::author)
softgait_add_test(test_tetrahedralize SOURCES test_tetrahedralize.cpp LIBS softgait::author)
softgait_add_test(test_shape SOURCES test_shape.cpp LIBS softgait::author)
softgait_add_test(test_spec SOURCES test_spec.cpp LIBS softgait::author)
softgait_add_test(test_muscles SOURCES test_muscles.cpp LIBS softgait::author)
softgait_add_test(test_calibration SOURCES test_calibration.cpp LIBS softgait::author)
softgait_add_test(test_pipeline SOURCES test_pipeline.cpp LIBS softgait::author softgait_stb)
# All five densities of a third-party organic model and a rescaled, rotated copy (minutes).
softgait_add_test(test_tetrahedralize_slow SOURCES test_tetrahedralize_slow.cpp LIBS softgait::author LABELS slow)
