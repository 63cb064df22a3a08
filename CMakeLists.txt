# Builds ftc_pin.plant._native, the compiled plant step (src/ftc_pin/plant/_native.cpp),
# against the headers and libraries of the pin wheel (Pinocchio, Boost.Python, eigenpy) and
# cmeel-eigen's Eigen headers, all from the build environment (pyproject.toml).
#
# The extension is optional: when a piece is missing, or FTC_PIN_NATIVE=0 is set at build
# time, nothing is built and ftc_pin runs its plain-Python plant path (the same results).
cmake_minimum_required(VERSION 3.18)
project(ftc_pin_native LANGUAGES NONE)

if(DEFINED ENV{FTC_PIN_NATIVE} AND "$ENV{FTC_PIN_NATIVE}" STREQUAL "0")
  message(WARNING "ftc_pin: FTC_PIN_NATIVE=0, the compiled plant step is not built")
  return()
endif()

include(CheckLanguage)
check_language(CXX)
if(NOT CMAKE_CXX_COMPILER)
  message(WARNING "ftc_pin: no C++ compiler; the compiled plant step is not built (the "
                  "plain-Python path is used)")
  return()
endif()
enable_language(CXX)

find_package(Python 3.10 COMPONENTS Interpreter Development.Module NumPy)
if(NOT Python_FOUND OR NOT Python_NumPy_FOUND)
  message(WARNING "ftc_pin: no Python development headers or numpy; the compiled plant step "
                  "is not built (the plain-Python path is used)")
  return()
endif()

# the cmeel prefix of the build environment: where the pin wheel puts Pinocchio and Boost
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
          "import importlib.metadata as m; d = m.distribution('pin'); print(d.locate_file('cmeel.prefix')); print(d.version)"
  OUTPUT_VARIABLE _ftc_out
  RESULT_VARIABLE _ftc_rc
  OUTPUT_STRIP_TRAILING_WHITESPACE)
if(NOT _ftc_rc EQUAL 0)
  message(WARNING "ftc_pin: cannot find the pin wheel (cmeel) in the build environment; the "
                  "compiled plant step is not built")
  return()
endif()
string(REPLACE "\n" ";" _ftc_out "${_ftc_out}")
list(GET _ftc_out 0 CMEEL_PREFIX)
list(GET _ftc_out 1 PIN_VERSION)

set(_py "${Python_VERSION_MAJOR}${Python_VERSION_MINOR}")
find_path(PINOCCHIO_INCLUDE pinocchio/algorithm/aba.hpp PATHS "${CMEEL_PREFIX}/include" NO_DEFAULT_PATH)
find_path(EIGEN_INCLUDE Eigen/Core PATHS "${CMEEL_PREFIX}/include/eigen3" NO_DEFAULT_PATH)
find_library(PINOCCHIO_LIB pinocchio_default PATHS "${CMEEL_PREFIX}/lib" NO_DEFAULT_PATH)
find_library(BOOST_PYTHON_LIB boost_python${_py} PATHS "${CMEEL_PREFIX}/lib" NO_DEFAULT_PATH)
find_library(EIGENPY_LIB eigenpy PATHS "${CMEEL_PREFIX}/lib" NO_DEFAULT_PATH)
foreach(_v PINOCCHIO_INCLUDE EIGEN_INCLUDE PINOCCHIO_LIB BOOST_PYTHON_LIB EIGENPY_LIB)
  if(NOT ${_v})
    message(WARNING "ftc_pin: ${_v} not found under ${CMEEL_PREFIX}; the compiled plant step "
                    "is not built (the plain-Python path is used)")
    return()
  endif()
endforeach()

file(SHA256 "${CMAKE_CURRENT_SOURCE_DIR}/src/ftc_pin/plant/_native.cpp" SOURCE_SHA256)
Python_add_library(_native MODULE WITH_SOABI src/ftc_pin/plant/_native.cpp)
target_compile_features(_native PRIVATE cxx_std_17)
target_include_directories(_native SYSTEM PRIVATE "${PINOCCHIO_INCLUDE}" "${EIGEN_INCLUDE}")
target_link_libraries(_native PRIVATE "${PINOCCHIO_LIB}" "${BOOST_PYTHON_LIB}" "${EIGENPY_LIB}"
                                      Python::NumPy)
# Pinocchio's interface definitions (pinocchioTargets.cmake), the extern template
# instantiations of libpinocchio_default (the ABA the Python binding runs), and no fused
# multiply-add: the same floating-point operations as the Python path
target_compile_definitions(
  _native
  PRIVATE PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION
          BOOST_MPL_LIMIT_LIST_SIZE=30
          BOOST_MPL_LIMIT_VECTOR_SIZE=30
          BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS
          BOOST_FUSION_INVOKE_MAX_ARITY=12
          FTC_PIN_PINOCCHIO_VERSION="${PIN_VERSION}"
          FTC_PIN_SOURCE_SHA256="${SOURCE_SHA256}")
target_compile_options(_native PRIVATE -O2 -ffp-contract=off)
# site-packages/ftc_pin/plant/ -> site-packages/cmeel.prefix/lib
set_target_properties(_native PROPERTIES INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib")
install(TARGETS _native LIBRARY DESTINATION ftc_pin/plant)
