# The report's data and page on a simulated project (~15 s).
s2m_add_test(report_test SOURCES report_test.cpp LIBS s2m_app s2m_sim)

# The page in headless Chromium (~30 s). Its npm package (playwright-core, pinned by
# browser/package-lock.json) is installed into the build tree when npm is found; without it, or
# without Debian's chromium, the test reports itself skipped and says why.
find_program(SCAN2MESH_NPM npm)
set(browser_modules ${CMAKE_CURRENT_BINARY_DIR}/browser/node_modules)
if(SCAN2MESH_NPM)
  set(browser_source ${CMAKE_CURRENT_SOURCE_DIR}/browser)
  set(browser_build ${CMAKE_CURRENT_BINARY_DIR}/browser)
  file(MAKE_DIRECTORY ${browser_build})
  add_custom_command(
    OUTPUT ${browser_modules}/.package-lock.json
    COMMAND ${CMAKE_COMMAND} -E copy ${browser_source}/package.json ${browser_source}/package-lock.json ${browser_build}
    COMMAND ${SCAN2MESH_NPM} ci --no-audit --no-fund --loglevel=error
    WORKING_DIRECTORY ${browser_build}
    DEPENDS ${browser_source}/package.json ${browser_source}/package-lock.json
    COMMENT "Installing the report browser test's npm package (playwright-core)")
  add_custom_target(report_browser_modules ALL DEPENDS ${browser_modules}/.package-lock.json)
endif()
add_test(NAME report_browser
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.sh $<TARGET_FILE:scan2mesh> $<TARGET_FILE:scan2mesh-sim>
          ${browser_modules} ${PROJECT_BINARY_DIR}/test-scratch/report_browser)
set_tests_properties(report_browser PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
