find_package(doctest REQUIRED)
find_package(Threads REQUIRED)

# One doctest main, compiled once and linked into every test program.
add_library(freemo_test_main STATIC test_main.cpp)
target_link_libraries(freemo_test_main PUBLIC freemo::freemo doctest::doctest Threads::Threads freemo_project_flags)

set(FREEMO_GOLDEN_DIR "${CMAKE_CURRENT_SOURCE_DIR}/golden")

# freemo_test(NAME source...): a test program in <build>/bin, registered with CTest under its name.
function(freemo_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE freemo_test_main)
  target_compile_definitions(${name} PRIVATE FREEMO_GOLDEN_DIR="${FREEMO_GOLDEN_DIR}"
                                             FREEMO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_test(NAME ${name} COMMAND ${name})
endfunction()

# ---- grouped test programs -------------------------------------------------------------------------------------------
# Compiling is nearly all of the suite's cost, and most of a test file's compile time goes to what every file of its
# area repeats: parsing the same Eigen/xtensor/doctest headers and instantiating and optimising the same templates
# (Eigen's products, xtensor's assignments, the layers at the same sizes). So the files of each group below are
# compiled as ONE translation unit (a CMake unity build; each file keeps its names in a namespace of its own) into one
# program, bin/freemo_tests_<group>. Every file is still its own CTest test under its own name, which runs the
# group's program on that file's test cases only (doctest --source-file); it fails when no test case was selected.
# A test file in no group (any new one) is its own program bin/<name>, as is every file with
# -DFREEMO_TEST_GROUPS=OFF (e.g. to build and debug one file alone).
option(FREEMO_TEST_GROUPS "Compile the grouped test files of tests/CMakeLists.txt as one program per group" ON)
# -DFREEMO_UNIT_TESTS=OFF leaves out every unit-test program (the groups, the single files, tests/fuzz's replay) and
# keeps the rest: the compile-fail, package and command-line tests and the programs those run. tests/run.sh builds
# the unit tests once, in its sanitizer pass, and its Release pass with this OFF.
option(FREEMO_UNIT_TESTS "Build and register the unit-test programs of tests/" ON)
set(FREEMO_TEST_GROUP_NAMES recurrent model parity layers motion audio pipeline metrics)
set(FREEMO_TEST_GROUP_recurrent test_lstm test_gru test_parity_recurrent test_packed_gemm test_bf16 test_fp32_gemm)
set(FREEMO_TEST_GROUP_model test_model_gradients test_model_parity test_model_parity_full test_model_checkpoint
                            test_missing_points test_policy_composition test_bf16_model test_bench_flops)
set(FREEMO_TEST_GROUP_parity test_parity_optim test_parity_conv test_parity_norm test_parity_dense test_parity_loss)
set(FREEMO_TEST_GROUP_layers test_conv test_norm test_dropout test_loss test_composition test_user_layer test_optim
                             test_threads test_checkpoint test_attention)
set(FREEMO_TEST_GROUP_motion test_dataset test_motion_io test_motion_real_data test_motion_ted test_skeleton
                             test_official_checkpoint test_normalize test_bvh test_auto_label test_npy)
set(FREEMO_TEST_GROUP_audio test_mfcc test_resample test_mfcc_streaming test_prosody test_audio_file test_textgrid)
set(FREEMO_TEST_GROUP_pipeline test_train test_generate test_switch test_switch_spec test_input_limits)
set(FREEMO_TEST_GROUP_metrics test_metrics test_metrics_nets)
# The renderer's tests draw with Cairo (freemo::render): a group only where the kit has that target.
if(TARGET freemo::render)
  list(APPEND FREEMO_TEST_GROUP_NAMES render)
  set(FREEMO_TEST_GROUP_render test_render test_render_video test_render_page)
endif()

file(GLOB _freemo_test_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp")
list(REMOVE_ITEM _freemo_test_sources "${CMAKE_CURRENT_SOURCE_DIR}/test_main.cpp")
if(FREEMO_TEST_GROUPS AND FREEMO_UNIT_TESTS)
  foreach(_group IN LISTS FREEMO_TEST_GROUP_NAMES)
    set(_target freemo_tests_${_group})
    set(_group_sources "")
    foreach(_name IN LISTS FREEMO_TEST_GROUP_${_group})
      set(_src "${CMAKE_CURRENT_SOURCE_DIR}/${_name}.cpp")
      if(NOT _src IN_LIST _freemo_test_sources)
        message(FATAL_ERROR "tests/CMakeLists.txt: group ${_group} names ${_name}, but there is no tests/${_name}.cpp")
      endif()
      list(REMOVE_ITEM _freemo_test_sources "${_src}")
      list(APPEND _group_sources "${_src}")
      add_test(NAME ${_name} COMMAND ${_target} "--source-file=*/${_name}.cpp")
      set_tests_properties(${_name} PROPERTIES FAIL_REGULAR_EXPRESSION "test cases: +0 \\|")
    endforeach()
    add_executable(${_target} ${_group_sources})
    set_target_properties(${_target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE BATCH UNITY_BUILD_BATCH_SIZE 0)
    target_link_libraries(${_target} PRIVATE freemo_test_main)
    target_compile_definitions(${_target} PRIVATE FREEMO_GOLDEN_DIR="${FREEMO_GOLDEN_DIR}"
                                                  FREEMO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  endforeach()
endif()
# Programs that other tests run with their own setup (examples/cli/synthetic.tests.cmake runs test_synthetic_data on
# the set it generates, as synthetic.check): built here, not registered on their own.
set(FREEMO_TEST_PROGRAMS_RUN_ELSEWHERE test_synthetic_data)
foreach(_src IN LISTS _freemo_test_sources)
  get_filename_component(_name "${_src}" NAME_WE)
  if(_name IN_LIST FREEMO_TEST_PROGRAMS_RUN_ELSEWHERE)
    if(NOT FREEMO_BUILD_EXAMPLES)  # nothing runs it then
      continue()
    endif()
    add_executable(${_name} "${_src}")
    target_link_libraries(${_name} PRIVATE freemo_test_main)
    target_compile_definitions(${_name} PRIVATE FREEMO_GOLDEN_DIR="${FREEMO_GOLDEN_DIR}"
                                               FREEMO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  elseif(FREEMO_UNIT_TESTS)
    freemo_test(${_name} "${_src}")
  endif()
endforeach()

# The renderer's tests draw with Cairo: they link freemo::render (the kit plus Cairo, top-level CMakeLists.txt).
if(TARGET freemo_tests_render)
  target_link_libraries(freemo_tests_render PRIVATE freemo::render)
endif()
foreach(_t test_render test_render_video test_render_page)
  if(TARGET ${_t})
    if(NOT TARGET freemo::render)
      message(FATAL_ERROR "tests/${_t}.cpp needs Cairo (Debian: libcairo2-dev; install-deps.sh installs it)")
    endif()
    target_link_libraries(${_t} PRIVATE freemo::render)
  endif()
endforeach()

# ---- compile-fail tests: contract violations must be rejected with our message -----------------------------------
# In the Release configuration only: they check what the compiler says, which the sanitizers do not change (and each
# is a compile of its own, one at a time).
if(NOT FREEMO_SANITIZE)
# Each case is built on demand (EXCLUDE_FROM_ALL) by one test, `compile_fail.<case>`: the build must fail, and with
# the expected static_assert text in the compiler's output (expect_compile_error.cmake), so a case that breaks for an
# unrelated reason cannot pass.
function(freemo_compile_fail case expected)
  add_executable(compile_fail_${case} EXCLUDE_FROM_ALL compile_fail/${case}.cpp)
  target_link_libraries(compile_fail_${case} PRIVATE freemo::freemo freemo_project_flags)
  add_test(NAME compile_fail.${case}
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DTARGET=compile_fail_${case}
                   "-DEXPECTED=${expected}" -P ${CMAKE_CURRENT_SOURCE_DIR}/compile_fail/expect_compile_error.cmake)
  # One at a time (each runs a build in the build tree); a COST above the other tests' makes `ctest -j` start the
  # chain of them first, beside the rest, instead of leaving it to run alone at the end.
  set_tests_properties(compile_fail.${case} PROPERTIES RESOURCE_LOCK freemo_build_tree COST 100)
endfunction()

freemo_compile_fail(not_a_layer "freemo layer contract: the type has no member `using scalar_type")
freemo_compile_fail(missing_backward "freemo layer contract: missing `void backward(")
freemo_compile_fail(mixed_scalar "freemo::nn::Sequential: all layers must use the same scalar_type")
freemo_compile_fail(gradcheck_float "freemo::nn::gradcheck runs in double precision")
# The model's roles (include/freemo/model/concepts.hpp, optim/policy.hpp, audio/feature_extractor.hpp): each stops at the first missing member.
freemo_compile_fail(motion_encoder_without_sizes
                    "freemo MotionEncoder: missing `static constexpr std::size_t pose_dim, content_dim, style_dim`")
freemo_compile_fail(posterior_without_backward "freemo PosteriorEncoder: missing `void backward(Weights<T>, T* grads")
freemo_compile_fail(latent_decoder_without_reconstruct "freemo LatentDecoder: missing `void reconstruct(")
freemo_compile_fail(motion_decoder_other_code
                    "freemo MotionDecoder: missing `void forward(const Context&, Weights<T>, const Code& code")
freemo_compile_fail(prior_without_divergence "freemo Prior: missing `T divergence(Weights<T>")
freemo_compile_fail(prior_old_sample "freemo Prior: missing `void sample(Weights<T>, Tensor<T>& z")
freemo_compile_fail(rhythm_generator_without_sizes
                    "freemo RhythmGenerator: missing `static constexpr std::size_t audio_dim, pose_dim`")
freemo_compile_fail(branch_latent_mismatch "PoseModeBranch: posterior, latent decoder and prior must agree on latent_dim")
freemo_compile_fail(freemo_branches_swapped "freemo FreeMo: the pose-mode branch (first argument) needs")
freemo_compile_fail(optimizer_without_restore "freemo Optimizer: missing `void restore(const io::Checkpoint&)`")
freemo_compile_fail(reducer_without_ordered_sum "GradientReducer: needs `ordered_sum(std::span<const T* const> local")
freemo_compile_fail(loss_term_without_value "freemo LossTerm: missing `double value(Mode, const Window<T>&")
freemo_compile_fail(streaming_detector_without_decide "freemo StreamingSwitchDetector: missing `int decide(")
freemo_compile_fail(labeller_without_label "freemo TrainingLabeller: missing `int label(const Tensor<T>& window")
freemo_compile_fail(distribution_without_backward "freemo PosteriorDistribution: missing `void sample(")
freemo_compile_fail(feature_extractor_without_rate "freemo FeatureExtractor: missing `double rows_per_second() const`")
freemo_compile_fail(fusion_without_backward "freemo BranchFusion: missing `void backward(const Tensor<T>& pose")
freemo_compile_fail(switch_detector_without_codes "freemo SwitchDetector: missing `codes(std::size_t n_chunks) const`")

# The positive control must build and run: proves the cases above fail for their own reason.
add_executable(compile_ok_layer EXCLUDE_FROM_ALL compile_fail/layer_ok.cpp)
target_link_libraries(compile_ok_layer PRIVATE freemo::freemo freemo_project_flags)
add_test(NAME compile_fail.control_builds COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target compile_ok_layer)
set_tests_properties(compile_fail.control_builds PROPERTIES RESOURCE_LOCK freemo_build_tree FIXTURES_SETUP cf_control)
add_test(NAME compile_fail.control_runs COMMAND compile_ok_layer)
set_tests_properties(compile_fail.control_runs PROPERTIES FIXTURES_REQUIRED cf_control)
add_executable(compile_ok_model_roles EXCLUDE_FROM_ALL compile_fail/model_roles_ok.cpp)
target_link_libraries(compile_ok_model_roles PRIVATE freemo::freemo freemo_project_flags)
add_test(NAME compile_fail.model_control_builds
         COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target compile_ok_model_roles)
set_tests_properties(compile_fail.model_control_builds PROPERTIES RESOURCE_LOCK freemo_build_tree
                     FIXTURES_SETUP cf_model_control)
add_test(NAME compile_fail.model_control_runs COMMAND compile_ok_model_roles)
set_tests_properties(compile_fail.model_control_runs PROPERTIES FIXTURES_REQUIRED cf_model_control)
endif()

# ---- the installed package works for a project outside the kit ------------------------------------------------------
# In the Release configuration only: the test installs the headers and builds a consumer with its own flags, so the
# sanitizer configuration (tests/run.sh) would repeat the same check and its nested build.
# It also builds a consumer of freemo::nn alone (no FFTW, libsndfile or libsoxr may reach its program) and, where the
# source tree has examples/extend/CMakeLists.txt, that folder as a project of its own against the installed package.
if(NOT FREEMO_SANITIZE)
  add_test(NAME package.install_and_consume
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
                   -DWORK_DIR=${CMAKE_BINARY_DIR}/consumer-test -DKIT_SOURCE_DIR=${PROJECT_SOURCE_DIR}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/install_and_build.cmake)
  # The longest test (it builds three projects): a high COST makes `ctest -j` start it first, beside the others,
  # instead of last and alone.
  set_tests_properties(package.install_and_consume PROPERTIES COST 1000)
  # Where the kit has freemo::bench (Google Benchmark found): a tiny generator benchmark built out of tree with
  # freemo_add_generator_benchmark against a fresh install, and run.
  if(TARGET freemo_bench)
    add_test(NAME package.generator_benchmark
             COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${CMAKE_BINARY_DIR}
                     -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer/bench
                     -DWORK_DIR=${CMAKE_BINARY_DIR}/consumer-bench-test
                     -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/generator_benchmark.cmake)
    set_tests_properties(package.generator_benchmark PROPERTIES COST 500)
  endif()
endif()

# The headers of each target (the table in CMakeLists.txt) reach, through their includes, only headers of that target
# and of those it builds on, and only library headers of what those targets link.
find_package(Python3 3.8 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  set(_freemo_target_args "")
  foreach(_t nn audio motion freemo render mpi bench)
    set(_tgt freemo_${_t})
    if(_t STREQUAL "freemo")
      set(_tgt freemo)
    endif()
    if(TARGET ${_tgt})
      list(APPEND _freemo_target_args --target "${_t}=$<JOIN:$<TARGET_PROPERTY:${_tgt},INTERFACE_LINK_LIBRARIES>,|>")
    endif()
  endforeach()
  add_test(NAME package.component_headers
           COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/consumer/check_target_headers.py
                   ${PROJECT_SOURCE_DIR} ${_freemo_target_args})
  # bench/run_model_benchmarks.py's table over several rounds (--rounds): medians of the rounds' own ratios. The
  # Release pass only: it runs no kit code.
  if(NOT FREEMO_SANITIZE)
    add_test(NAME bench.model_runner_rounds
             COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/test_model_benchmark_rounds.py)
    set_tests_properties(bench.model_runner_rounds PROPERTIES PASS_REGULAR_EXPRESSION "all checks passed")
  endif()
else()
  message(STATUS "package.component_headers and bench.model_runner_rounds skipped: they need Python 3")
endif()
if(FREEMO_UNIT_TESTS)
  add_subdirectory(fuzz)
endif()
