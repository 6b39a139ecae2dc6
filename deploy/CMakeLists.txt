# Deployment support: the start-up check of the Cyclone DDS configuration and the
# controller-table signatures (sources in common/, built here until they move), and the
# operator tools built on them. Included from deploy/packaging.cmake.
find_package(tinyxml2 QUIET)
if(NOT tinyxml2_FOUND)
  message(WARNING "libtinyxml2-dev is not installed: the DDS configuration check, safescad-sign, "
                  "safescad-dds-config, the multihost/security suites and the packages are skipped")
  return()
endif()
add_library(safescad_deploy_support STATIC
  ${SAFESCAD_SOURCE_DIR}/common/src/dds_config.cpp
  ${SAFESCAD_SOURCE_DIR}/common/src/table_signature.cpp)
target_link_libraries(safescad_deploy_support
  PUBLIC safescad_common OpenSSL::Crypto
  PRIVATE tinyxml2::tinyxml2)

# safescad-sign: sign / verify controller tables (and make a signing key pair).
add_executable(safescad-sign tools/safescad-sign.cpp)
target_link_libraries(safescad-sign PRIVATE safescad_deploy_support)

# safescad-dds-config: check CYCLONEDDS_URI (or --uri) as the stages will, print the summary.
add_executable(safescad-dds-config tools/safescad-dds-config.cpp)
target_link_libraries(safescad-dds-config PRIVATE safescad_deploy_support)
