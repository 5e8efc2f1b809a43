#!/bin/sh
# Install what the C++ export tests (tests/test_cpp_export.py) and benchmarks/cpp_vs_python.py compile
# against: a C++ compiler, OMPL (Debian's libompl-dev, 1.5) and Eigen 3. Debian/Ubuntu only; needs root.
# Does nothing when all three are already there.
set -eu

have_compiler() { command -v g++ >/dev/null 2>&1 || command -v c++ >/dev/null 2>&1; }
have_ompl() { ls /usr/include/ompl-*/ompl/base/Constraint.h >/dev/null 2>&1; }
have_eigen() { [ -f /usr/include/eigen3/Eigen/Core ]; }

if have_compiler && have_ompl && have_eigen; then
    exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
    echo "install_cpp_deps.sh: run as root (or: sudo apt-get install g++ libompl-dev libeigen3-dev)" >&2
    exit 1
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "install_cpp_deps.sh: no apt-get here; install a C++ compiler, OMPL >= 1.4 and Eigen 3 yourself" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
if ! apt-get install -y --no-install-recommends g++ libompl-dev libeigen3-dev; then
    apt-get update
    apt-get install -y --no-install-recommends g++ libompl-dev libeigen3-dev
fi
