#include "eha/common.h"

const char *eha_version(void) { return "0.1.0"; }
