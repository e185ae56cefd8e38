# Installs the C library for C users: `cmake --install BUILD --prefix PREFIX` puts
#   lib/libeharuntime.a (or .so with -DBUILD_SHARED_LIBS=ON), lib/libeharuntime_rt.*,
#   include/eha/...           the headers (a header from `ehatrack export` includes them),
#   bin/eharun                the standalone real-time program,
#   lib/cmake/ehatrack/       ehatrackConfig.cmake: find_package(ehatrack) gives
#                             ehatrack::eharuntime and ehatrack::eharuntime_rt,
#   lib/pkgconfig/            eharuntime.pc and eharuntime_rt.pc for pkg-config.
include(CMakePackageConfigHelpers)
set(EHA_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/ehatrack)

install(TARGETS ${EHA_INSTALL_TARGETS} EXPORT ehatrackTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(EHA_RT)
  install(DIRECTORY ${EHA_INCLUDE}/eha DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
else()
  install(DIRECTORY ${EHA_INCLUDE}/eha DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} PATTERN rt EXCLUDE)
endif()
install(EXPORT ehatrackTargets NAMESPACE ehatrack:: DESTINATION ${EHA_CMAKE_DIR})

configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/ehatrackConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/ehatrackConfig.cmake INSTALL_DESTINATION ${EHA_CMAKE_DIR})
# 0.x: a new minor version may change the config struct, so only the same minor is compatible.
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/ehatrackConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ehatrackConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/ehatrackConfigVersion.cmake DESTINATION ${EHA_CMAKE_DIR})

# pkg-config: a static library lists what it needs in Libs, a shared one in Libs.private.
set(EHA_PC_DEPS_eharuntime "")
if(MATH_LIB)
  set(EHA_PC_DEPS_eharuntime "-lm")
endif()
set(EHA_PC_DEPS_eharuntime_rt "-pthread")
if(EHA_HAVE_COMEDI)
  string(APPEND EHA_PC_DEPS_eharuntime_rt " -lcomedi")
endif()
if(RT_LIB)
  string(APPEND EHA_PC_DEPS_eharuntime_rt " -lrt")
endif()
file(RELATIVE_PATH EHA_PC_REL /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
string(REGEX REPLACE "/$" "" EHA_PC_REL "${EHA_PC_REL}")
foreach(pc eharuntime eharuntime_rt)
  if(TARGET ${pc})
    if(BUILD_SHARED_LIBS)
      set(EHA_PC_LIBS "Libs: -L\${libdir} -l${pc}\nLibs.private: ${EHA_PC_DEPS_${pc}}")
    else()
      set(EHA_PC_LIBS "Libs: -L\${libdir} -l${pc} ${EHA_PC_DEPS_${pc}}")
    endif()
    configure_file(${CMAKE_CURRENT_LIST_DIR}/${pc}.pc.in ${CMAKE_CURRENT_BINARY_DIR}/${pc}.pc @ONLY)
    install(FILES ${CMAKE_CURRENT_BINARY_DIR}/${pc}.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
  endif()
endforeach()
