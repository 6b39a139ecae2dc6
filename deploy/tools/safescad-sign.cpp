// safescad-sign: the synthesiser's / operator's signing tool for controller tables.
// `keygen` makes an Ed25519 key pair, `sign` writes the detached `<table>.sig`
// (format: common/signing/include/safescad/table_signature.hpp, docs/deploy.md), `verify`
// checks a table and its signature as the planner does.
#include <sys/stat.h>

#include <openssl/evp.h>
#include <openssl/pem.h>

#include <cstdio>
#include <memory>

#include <CLI/CLI.hpp>

#include "safescad/controller_table.hpp"
#include "safescad/table_signature.hpp"

using namespace safescad;

namespace {
int keygen(const std::string& priv, const std::string& pub) {
  EVP_PKEY* k = EVP_PKEY_Q_keygen(nullptr, nullptr, "ED25519");
  if (!k) {
    std::fprintf(stderr, "safescad-sign: key generation failed\n");
    return 1;
  }
  std::unique_ptr<EVP_PKEY, decltype(&EVP_PKEY_free)> key(k, EVP_PKEY_free);
  const mode_t old = umask(077);
  FILE* f = std::fopen(priv.c_str(), "wx");
  umask(old);
  if (!f) {
    std::fprintf(stderr, "safescad-sign: cannot create %s (it must not exist yet)\n", priv.c_str());
    return 1;
  }
  const bool ok1 = PEM_write_PrivateKey(f, k, nullptr, nullptr, 0, nullptr, nullptr) == 1;
  std::fclose(f);
  FILE* g = std::fopen(pub.c_str(), "w");
  const bool ok2 = g && PEM_write_PUBKEY(g, k) == 1;
  if (g) std::fclose(g);
  if (!ok1 || !ok2) {
    std::fprintf(stderr, "safescad-sign: cannot write %s / %s\n", priv.c_str(), pub.c_str());
    return 1;
  }
  auto id = signing::key_id_of(pub);
  std::printf("wrote %s (private, mode 0600) and %s (public, key-id %s)\n", priv.c_str(), pub.c_str(),
              id ? id->c_str() : "?");
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"safescad-sign: sign controller tables with the synthesiser's key and verify them as the planner does."};
  app.require_subcommand(1);
  std::string table, key, pub, sig;
  auto* kg = app.add_subcommand("keygen", "create an Ed25519 signing key pair");
  kg->add_option("--private", key, "private key file to create (PEM, mode 0600)")->required();
  kg->add_option("--public", pub, "public key file to write (PEM)")->required();
  auto* s = app.add_subcommand("sign", "write <table>.sig for a table file");
  s->add_option("table", table, "controller table file (JSON)")->required();
  s->add_option("--key", key, "private key (PEM: Ed25519 or ECDSA P-256)")->required();
  s->add_option("--out", sig, "signature file (default <table>.sig)");
  auto* v = app.add_subcommand("verify", "verify a table file against its signature");
  v->add_option("table", table, "controller table file (JSON)")->required();
  v->add_option("--public", pub, "public key (PEM)")->required();
  v->add_option("--sig", sig, "signature file (default <table>.sig)");
  CLI11_PARSE(app, argc, argv);

  if (kg->parsed()) return keygen(key, pub);
  auto t = load_table_file(table);
  if (!t) {
    std::fprintf(stderr, "safescad-sign: %s\n", t.error().message.c_str());
    return 1;
  }
  if (sig.empty()) sig = signing::signature_path(table);
  if (s->parsed()) {
    auto r = signing::sign(*t, key);
    if (!r) {
      std::fprintf(stderr, "safescad-sign: %s\n", r.error().message.c_str());
      return 1;
    }
    if (auto w = signing::save(*r, sig); !w) {
      std::fprintf(stderr, "safescad-sign: %s\n", w.error().message.c_str());
      return 1;
    }
    std::printf("signed table '%s' v%u (sha256 %s) with key-id %s: %s\n", t->id.c_str(), t->version,
                r->sha256.substr(0, 12).c_str(), r->key_id.c_str(), sig.c_str());
    return 0;
  }
  auto loaded = signing::load(sig);
  if (!loaded) {
    std::fprintf(stderr, "safescad-sign: %s\n", loaded.error().message.c_str());
    return 1;
  }
  if (auto r = signing::verify(*t, *loaded, pub); !r) {
    std::fprintf(stderr, "safescad-sign: %s: %s\n", table.c_str(), r.error().message.c_str());
    return 1;
  }
  std::printf("%s: signature valid (table '%s' v%u, key-id %s)\n", table.c_str(), t->id.c_str(), t->version,
              loaded->key_id.c_str());
  return 0;
}
