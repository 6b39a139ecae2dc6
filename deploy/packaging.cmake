# Deployment: support library and tools (deploy/CMakeLists.txt), install rules for the
# executables, configuration, DDS profiles, security script and systemd units, and CPack
# Debian packages, one per component:
#   safescad-common    DDS profiles, shared settings, security script, operator tools
#   safescad-monitor, -analyse, -plan, -execute   one stage each, with its config and unit
#   safescad-synth     the offline synthesiser and problem specs (if built)
# Configuration and units go to absolute paths (/etc/safescad, /lib/systemd/system), so a
# staging install is `DESTDIR=/tmp/stage cmake --install build`; packages: `cpack -G DEB`
# in the build directory (docs/deploy.md). Included at the end of the top-level CMakeLists.txt.
add_subdirectory(${CMAKE_CURRENT_LIST_DIR} ${CMAKE_BINARY_DIR}/deploy)
if(NOT TARGET safescad_deploy_support)
  return()  # deploy/CMakeLists.txt said why
endif()

# The units name /usr/bin/...: install there unless told otherwise (-DCMAKE_INSTALL_PREFIX=...,
# then also -DSAFESCAD_PACKAGE_PREFIX=... so the units point at the right place).
if(CMAKE_INSTALL_PREFIX_INITIALIZED_TO_DEFAULT)
  set(CMAKE_INSTALL_PREFIX "/usr" CACHE PATH "install prefix" FORCE)
endif()
set(SAFESCAD_ETC_DIR "/etc/safescad" CACHE PATH "where the packages put configuration")
set(SAFESCAD_UNIT_DIR "/lib/systemd/system" CACHE PATH "where the packages put systemd units")
set(SAFESCAD_PACKAGE_PREFIX "/usr" CACHE PATH "install prefix of the Debian packages")
set(SAFESCAD_BIN_DIR "${SAFESCAD_PACKAGE_PREFIX}/bin")
set(SAFESCAD_DATA_DIR "${SAFESCAD_PACKAGE_PREFIX}/share/safescad")
set(_d ${CMAKE_CURRENT_LIST_DIR})

# The installed analyse.toml names the dnn model and regions by their installed paths (the
# relative paths of deploy/config/analyse.toml only resolve in a source tree).
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_d}/config/analyse.toml)
file(READ ${_d}/config/analyse.toml _analyse_toml)
string(REPLACE "model = \"models/" "model = \"${SAFESCAD_DATA_DIR}/models/" _analyse_toml "${_analyse_toml}")
string(REPLACE "regions = \"models/" "regions = \"${SAFESCAD_DATA_DIR}/models/" _analyse_toml "${_analyse_toml}")
file(WRITE ${CMAKE_BINARY_DIR}/deploy/config/analyse.toml "${_analyse_toml}")
foreach(stage monitor analyse plan execute)
  install(TARGETS safescad-${stage} RUNTIME DESTINATION bin COMPONENT ${stage})
  if(stage STREQUAL "analyse")
    install(FILES ${CMAKE_BINARY_DIR}/deploy/config/analyse.toml DESTINATION ${SAFESCAD_ETC_DIR} COMPONENT analyse)
  else()
    install(FILES ${_d}/config/${stage}.toml DESTINATION ${SAFESCAD_ETC_DIR} COMPONENT ${stage})
  endif()
  configure_file(${_d}/systemd/safescad-${stage}.service.in ${CMAKE_BINARY_DIR}/deploy/safescad-${stage}.service @ONLY)
  install(FILES ${CMAKE_BINARY_DIR}/deploy/safescad-${stage}.service DESTINATION ${SAFESCAD_UNIT_DIR} COMPONENT ${stage})
  # Maintainer scripts: enable and (re)start the service on install, stop it on removal.
  foreach(script postinst prerm postrm)
    set(SAFESCAD_STAGE ${stage})
    configure_file(${_d}/systemd/${script}.in ${CMAKE_BINARY_DIR}/deploy/${stage}/${script} @ONLY)
  endforeach()
  file(WRITE ${CMAKE_BINARY_DIR}/deploy/${stage}/conffiles "${SAFESCAD_ETC_DIR}/${stage}.toml\n")
  string(TOUPPER ${stage} _S)
  set(CPACK_DEBIAN_${_S}_PACKAGE_CONTROL_EXTRA
      "${CMAKE_BINARY_DIR}/deploy/${stage}/postinst;${CMAKE_BINARY_DIR}/deploy/${stage}/prerm;${CMAKE_BINARY_DIR}/deploy/${stage}/postrm;${CMAKE_BINARY_DIR}/deploy/${stage}/conffiles")
  set(CPACK_COMPONENT_${_S}_DEPENDS common)
  set(CPACK_COMPONENT_${_S}_DESCRIPTION "Safe-SCAD ${stage} stage: executable, configuration and systemd service")
endforeach()
# Every shipped controller table: the knee default and the front members of docs/validation.md.
file(GLOB _controllers ${_d}/controllers/*.json)
install(FILES ${_controllers} DESTINATION share/safescad/controllers COMPONENT plan)
# Every shipped model with its regions and build report (the default takeover-v2 and the
# opt-in robustly trained takeover-v2-ibp, docs/dnn.md).
file(GLOB _models ${_d}/models/*.json)
install(FILES ${_models} DESTINATION share/safescad/models COMPONENT analyse)

install(TARGETS safescad-up safescad-table safescad-sign safescad-dds-config RUNTIME DESTINATION bin COMPONENT common)
install(FILES ${_d}/cyclonedds/loopback.xml ${_d}/cyclonedds/multihost.xml ${_d}/cyclonedds/secure.xml
        DESTINATION ${SAFESCAD_ETC_DIR}/cyclonedds COMPONENT common)
install(FILES ${_d}/systemd/safescad.env DESTINATION ${SAFESCAD_ETC_DIR} COMPONENT common)
install(PROGRAMS ${_d}/security/make-security.sh DESTINATION share/safescad/security COMPONENT common)
install(FILES ${_d}/README.md DESTINATION share/doc/safescad-common COMPONENT common)
file(WRITE ${CMAKE_BINARY_DIR}/deploy/common/conffiles
     "${SAFESCAD_ETC_DIR}/safescad.env\n${SAFESCAD_ETC_DIR}/cyclonedds/loopback.xml\n${SAFESCAD_ETC_DIR}/cyclonedds/multihost.xml\n${SAFESCAD_ETC_DIR}/cyclonedds/secure.xml\n")
set(CPACK_DEBIAN_COMMON_PACKAGE_CONTROL_EXTRA "${CMAKE_BINARY_DIR}/deploy/common/conffiles")
set(CPACK_COMPONENT_COMMON_DESCRIPTION "Safe-SCAD shared files: Cyclone DDS profiles, settings, security script, operator tools")
set(_components common monitor analyse plan execute)
if(TARGET safescad-synth)
  install(TARGETS safescad-synth RUNTIME DESTINATION bin COMPONENT synth)
  install(FILES ${_d}/spec/default-instance.toml DESTINATION share/safescad/spec COMPONENT synth)
  set(CPACK_COMPONENT_SYNTH_DESCRIPTION "Safe-SCAD offline controller synthesiser")
  list(APPEND _components synth)
endif()

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME safescad)
set(CPACK_PACKAGE_VENDOR "Safe-SCAD")
set(CPACK_PACKAGE_CONTACT "Safe-SCAD team <safescad@localhost>")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Safe-SCAD driver-attentiveness manager (MAPE loop over Cyclone DDS)")
set(CPACK_PACKAGING_INSTALL_PREFIX ${SAFESCAD_PACKAGE_PREFIX})
set(CPACK_COMPONENTS_ALL ${_components})
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_ENABLE_COMPONENT_DEPENDS ON)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_COMMON_PACKAGE_DEPENDS "openssl")
include(CPack)
