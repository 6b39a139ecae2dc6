<?xml version="1.0" encoding="UTF-8"?>
<!-- DDS Security for a Safe-SCAD participant: authentication (PKI-DH), access control
     (signed governance and permissions) and cryptography, with the material made by
     deploy/security/make-security.sh. Combine it with a network profile, e.g.
       CYCLONEDDS_URI=file:///etc/safescad/cyclonedds/multihost.xml,file:///etc/safescad/cyclonedds/secure.xml
     Per process:
       SAFESCAD_SECURITY_DIR  where ca.pem, governance.p7s, permissions.p7s and identities/ are
       SAFESCAD_IDENTITY      this participant's identity: monitor, analyse, plan, execute or operator -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <Security>
      <Authentication>
        <IdentityCA>file:${SAFESCAD_SECURITY_DIR:-/etc/safescad/security}/ca.pem</IdentityCA>
        <IdentityCertificate>file:${SAFESCAD_SECURITY_DIR:-/etc/safescad/security}/identities/${SAFESCAD_IDENTITY:-SAFESCAD_IDENTITY-is-unset}.pem</IdentityCertificate>
        <PrivateKey>file:${SAFESCAD_SECURITY_DIR:-/etc/safescad/security}/identities/${SAFESCAD_IDENTITY:-SAFESCAD_IDENTITY-is-unset}.key</PrivateKey>
      </Authentication>
      <AccessControl>
        <PermissionsCA>file:${SAFESCAD_SECURITY_DIR:-/etc/safescad/security}/ca.pem</PermissionsCA>
        <Governance>file:${SAFESCAD_SECURITY_DIR:-/etc/safescad/security}/governance.p7s</Governance>
        <Permissions>file:${SAFESCAD_SECURITY_DIR:-/etc/safescad/security}/permissions.p7s</Permissions>
      </AccessControl>
      <Cryptographic/>
    </Security>
  </Domain>
</CycloneDDS>
