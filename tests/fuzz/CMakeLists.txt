# Fuzz targets of every reader of outside input (docs/reliability.md, "Fuzzing"). Each target is
# one fuzz_<name>.cpp defining LLVMFuzzerTestOneInput; its seed corpus is corpus/<name>/.
#  - Normal build (any compiler): fuzz_replay_<name> runs the corpus through the target once.
#  - S2M_FUZZ=ON (clang only, configured on its own): libFuzzer binaries with ASan and UBSan,
#    a replay of the corpus under the sanitizers, and a 10 s fuzz run per target (label "fuzz").
set(S2M_FUZZ_TARGETS ply pcd xyz kitti las ptx pts obj stl conf project pairs manifest)
set(S2M_FUZZ_CORPUS ${CMAKE_CURRENT_SOURCE_DIR}/corpus)

if(NOT S2M_FUZZ)
  foreach(t ${S2M_FUZZ_TARGETS})
    add_executable(fuzz_replay_${t} replay_main.cpp fuzz_${t}.cpp)
    target_include_directories(fuzz_replay_${t} PRIVATE ${PROJECT_SOURCE_DIR})
    target_link_libraries(fuzz_replay_${t} PRIVATE s2m_engine)
    add_test(NAME fuzz_replay_${t} COMMAND fuzz_replay_${t} ${S2M_FUZZ_CORPUS}/${t})
  endforeach()
  return()
endif()

if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "S2M_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()

# The reader sources alone: a fuzz build needs none of the stages, CGAL or Ceres.
set(S2M_FUZZ_READER_SOURCES
  pipeline/core/conf.cpp pipeline/core/errors.cpp pipeline/core/files.cpp pipeline/core/las.cpp
  pipeline/core/mesh_scan.cpp pipeline/core/pairs.cpp pipeline/core/ply.cpp pipeline/core/ptx.cpp
  pipeline/core/scan_io.cpp pipeline/core/text.cpp
  config/project.cpp config/schema.cpp config/templates.cpp config/vocabulary.cpp config/yaml_util.cpp
  pipeline/app/manifest.cpp)
list(TRANSFORM S2M_FUZZ_READER_SOURCES PREPEND ${PROJECT_SOURCE_DIR}/)

# Sanitizer reports must stop the run (a finding), not print and carry on.
set(S2M_FUZZ_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g -O1)

add_library(s2m_fuzz_readers STATIC ${S2M_FUZZ_READER_SOURCES})
target_include_directories(s2m_fuzz_readers PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(s2m_fuzz_readers PRIVATE ${S2M_FUZZ_FLAGS} -fsanitize=fuzzer-no-link)
target_link_libraries(s2m_fuzz_readers PUBLIC Eigen3::Eigen yaml-cpp OpenSSL::Crypto)

add_custom_target(fuzz_all)
foreach(t ${S2M_FUZZ_TARGETS})
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_compile_options(fuzz_${t} PRIVATE ${S2M_FUZZ_FLAGS} -fsanitize=fuzzer)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_${t} PRIVATE s2m_fuzz_readers)
  add_dependencies(fuzz_all fuzz_${t})
  # -runs=0 executes the seed corpus once and stops: the replay under the sanitizers.
  add_test(NAME fuzz_replay_${t} COMMAND fuzz_${t} -runs=0 ${S2M_FUZZ_CORPUS}/${t})
  # New inputs go to the build tree, never into the committed corpus.
  set(found ${CMAKE_CURRENT_BINARY_DIR}/found/${t})
  add_test(NAME fuzz_run_${t}
           COMMAND sh -c "mkdir -p '${found}' && exec '$<TARGET_FILE:fuzz_${t}>' -max_total_time=10 -timeout=10 -rss_limit_mb=2048 '${found}' '${S2M_FUZZ_CORPUS}/${t}'")
  set_tests_properties(fuzz_run_${t} PROPERTIES LABELS fuzz TIMEOUT 60)
endforeach()

# S2M_FUZZ_COVERAGE=ON: replay drivers with clang source coverage, for measuring how much of each
# reader the corpus reaches (tools/fuzz/run-fuzzers.sh --coverage).
option(S2M_FUZZ_COVERAGE "With S2M_FUZZ: also build coverage-instrumented replay drivers" OFF)
if(S2M_FUZZ_COVERAGE)
  set(S2M_COV_FLAGS -fprofile-instr-generate -fcoverage-mapping -O0 -g)
  add_library(s2m_cov_readers STATIC ${S2M_FUZZ_READER_SOURCES})
  target_include_directories(s2m_cov_readers PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_options(s2m_cov_readers PRIVATE ${S2M_COV_FLAGS})
  target_link_libraries(s2m_cov_readers PUBLIC Eigen3::Eigen yaml-cpp OpenSSL::Crypto)
  add_custom_target(fuzz_cov_all)
  foreach(t ${S2M_FUZZ_TARGETS})
    add_executable(fuzz_cov_${t} replay_main.cpp fuzz_${t}.cpp)
    target_compile_options(fuzz_cov_${t} PRIVATE ${S2M_COV_FLAGS})
    target_link_options(fuzz_cov_${t} PRIVATE -fprofile-instr-generate)
    target_link_libraries(fuzz_cov_${t} PRIVATE s2m_cov_readers)
    add_dependencies(fuzz_cov_all fuzz_cov_${t})
  endforeach()
endif()
