# Deployment support: the operator tools built on the DDS configuration check (safescad_dds)
# and the controller-table signatures (safescad_signing). Included from deploy/packaging.cmake.
add_library(safescad_deploy_support INTERFACE)
target_link_libraries(safescad_deploy_support INTERFACE safescad_dds safescad_signing CLI11::CLI11 OpenSSL::Crypto)

# safescad-sign: sign / verify controller tables (and make a signing key pair).
add_executable(safescad-sign tools/safescad-sign.cpp)
target_link_libraries(safescad-sign PRIVATE safescad_deploy_support)

# safescad-dds-config: check CYCLONEDDS_URI (or --uri) as the stages will, print the summary.
add_executable(safescad-dds-config tools/safescad-dds-config.cpp)
target_link_libraries(safescad-dds-config PRIVATE safescad_deploy_support)
