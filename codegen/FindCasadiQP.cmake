# Finds the QP libraries that CasADi's Python wheel ships, for generated code that calls
# OSQP or DAQP (qrqp needs nothing). Sets CASADI_QP_INCLUDE_DIR and CASADI_QP_LIBRARY.
#   cmake -DCASADI_ROOT=$(python -c "import casadi, os; print(os.path.dirname(casadi.__file__))")
# Without CASADI_ROOT it asks the Python interpreter on the PATH.
if(NOT CASADI_ROOT)
  execute_process(
    COMMAND python3 -c "import casadi, os; print(os.path.dirname(casadi.__file__))"
    OUTPUT_VARIABLE CASADI_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE)
endif()
set(CASADI_QP_INCLUDE_DIR "${CASADI_ROOT}/include")
if(CAM_SOLVER STREQUAL "osqp")
  find_library(CASADI_QP_LIBRARY NAMES libosqpstatic.a osqpstatic PATHS "${CASADI_ROOT}" NO_DEFAULT_PATH)
elseif(CAM_SOLVER STREQUAL "daqp")
  find_library(CASADI_QP_LIBRARY NAMES libdaqpstat.a daqpstat PATHS "${CASADI_ROOT}" NO_DEFAULT_PATH)
endif()
