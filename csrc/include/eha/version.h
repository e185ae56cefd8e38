/**
 * @file version.h
 * @brief The version of ehatrack: the one place it is written.
 *
 * CMake's project version, the Python package's version and eha_version()
 * are all read from this line.
 */
#ifndef EHA_VERSION_H
#define EHA_VERSION_H

#define EHA_VERSION "0.1.0"

#endif /* EHA_VERSION_H */
