// icepd command line: run, check, --version. PETSc options pass through to PETSc.
#include "icepd/app/app.hpp"

int main(int argc, char** argv) {
  return icepd::main_entry(argc, argv);
}
