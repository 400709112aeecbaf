# SOFTGAIT_SANITIZE=address,undefined: compile and link every target with these sanitizers
# (docs/reliability.md). UBSan findings abort, so a test fails instead of printing and going on.
# SOFTGAIT_FUZZ also instruments every target for libFuzzer's coverage feedback (clang only).
if(SOFTGAIT_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SOFTGAIT_FUZZ needs clang (configure with CC=clang CXX=clang++)")
  endif()
  if(NOT SOFTGAIT_SANITIZE)
    set(SOFTGAIT_SANITIZE "address,undefined")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(SOFTGAIT_SANITIZE)
  add_compile_options(-fsanitize=${SOFTGAIT_SANITIZE} -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=${SOFTGAIT_SANITIZE})
  if(SOFTGAIT_SANITIZE MATCHES "undefined")
    add_compile_options(-fno-sanitize-recover=undefined)
  endif()
endif()
