#include "safescad/table_signature.hpp"

#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/sha.h>
#include <openssl/x509.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

namespace safescad::signing {
namespace {

struct PkeyFree {
  void operator()(EVP_PKEY* k) const { EVP_PKEY_free(k); }
};
struct MdCtxFree {
  void operator()(EVP_MD_CTX* c) const { EVP_MD_CTX_free(c); }
};
using Pkey = std::unique_ptr<EVP_PKEY, PkeyFree>;
using MdCtx = std::unique_ptr<EVP_MD_CTX, MdCtxFree>;

std::string openssl_error() {
  const unsigned long e = ERR_get_error();
  if (!e) return "no OpenSSL detail";
  char buf[256];
  ERR_error_string_n(e, buf, sizeof buf);
  ERR_clear_error();
  return buf;
}

Result<Pkey> read_key(const std::string& path, bool is_private) {
  FILE* f = std::fopen(path.c_str(), "r");
  if (!f) return make_error("cannot open key '" + path + "': " + std::strerror(errno));
  EVP_PKEY* k =
      is_private ? PEM_read_PrivateKey(f, nullptr, nullptr, nullptr) : PEM_read_PUBKEY(f, nullptr, nullptr, nullptr);
  std::fclose(f);
  if (!k)
    return make_error("'" + path + "' is not a PEM " + (is_private ? "private" : "public") +
                      " key: " + openssl_error());
  return Pkey(k);
}

Result<std::string> algorithm_of(EVP_PKEY* k, const std::string& path) {
  if (EVP_PKEY_id(k) == EVP_PKEY_ED25519) return std::string("ed25519");
  if (EVP_PKEY_id(k) == EVP_PKEY_EC) {
    char group[64] = {};
    size_t len = 0;
    if (EVP_PKEY_get_utf8_string_param(k, "group", group, sizeof group, &len) == 1 &&
        (std::strcmp(group, "prime256v1") == 0 || std::strcmp(group, "P-256") == 0))
      return std::string("ecdsa-p256-sha256");
    return make_error("key '" + path + "': EC group '" + group + "' is not P-256");
  }
  return make_error("key '" + path + "': unsupported key type (use Ed25519 or ECDSA P-256)");
}

std::string hex(const unsigned char* p, size_t n) {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (size_t i = 0; i < n; ++i) {
    s += d[p[i] >> 4];
    s += d[p[i] & 15];
  }
  return s;
}

Result<std::string> key_id(EVP_PKEY* k) {
  unsigned char* der = nullptr;
  const int n = i2d_PUBKEY(k, &der);
  if (n <= 0) return make_error("cannot encode public key: " + openssl_error());
  unsigned char md[SHA256_DIGEST_LENGTH];
  SHA256(der, static_cast<size_t>(n), md);
  OPENSSL_free(der);
  return hex(md, 8);
}

std::string base64(const std::vector<unsigned char>& v) {
  std::string out(4 * ((v.size() + 2) / 3) + 1, '\0');
  const int n = EVP_EncodeBlock(reinterpret_cast<unsigned char*>(out.data()), v.data(), static_cast<int>(v.size()));
  out.resize(static_cast<size_t>(n));
  return out;
}

std::optional<std::vector<unsigned char>> unbase64(const std::string& s) {
  if (s.empty() || s.size() % 4) return std::nullopt;
  std::vector<unsigned char> out(s.size() / 4 * 3);
  const int n =
      EVP_DecodeBlock(out.data(), reinterpret_cast<const unsigned char*>(s.data()), static_cast<int>(s.size()));
  if (n < 0) return std::nullopt;
  size_t len = static_cast<size_t>(n);
  if (s.size() >= 1 && s[s.size() - 1] == '=') --len;
  if (s.size() >= 2 && s[s.size() - 2] == '=') --len;
  out.resize(len);
  return out;
}

const EVP_MD* md_for(const std::string& alg) { return alg == "ed25519" ? nullptr : EVP_sha256(); }

}  // namespace

std::string signature_path(const std::string& table_path) { return table_path + ".sig"; }

Result<std::string> key_id_of(const std::string& public_key_path) {
  auto k = read_key(public_key_path, false);
  if (!k) return k.error();
  return key_id(k->get());
}

Result<TableSignature> sign(const ControllerTable& t, const std::string& key_path) {
  auto k = read_key(key_path, true);
  if (!k) return k.error();
  auto alg = algorithm_of(k->get(), key_path);
  if (!alg) return alg.error();
  const std::string content = canonical_content(t);
  MdCtx ctx(EVP_MD_CTX_new());
  size_t len = 0;
  if (!ctx || EVP_DigestSignInit(ctx.get(), nullptr, md_for(*alg), nullptr, k->get()) != 1 ||
      EVP_DigestSign(ctx.get(), nullptr, &len, reinterpret_cast<const unsigned char*>(content.data()),
                     content.size()) != 1)
    return make_error("signing with '" + key_path + "' failed: " + openssl_error());
  TableSignature s;
  s.signature.resize(len);
  if (EVP_DigestSign(ctx.get(), s.signature.data(), &len, reinterpret_cast<const unsigned char*>(content.data()),
                     content.size()) != 1)
    return make_error("signing with '" + key_path + "' failed: " + openssl_error());
  s.signature.resize(len);
  s.algorithm = *alg;
  s.table_id = t.id;
  s.table_version = t.version;
  s.sha256 = sha256_hex(content);
  auto id = key_id(k->get());
  if (!id) return id.error();
  s.key_id = *id;
  return s;
}

Result<void> verify_bytes(const ControllerTable& t, const std::vector<unsigned char>& signature,
                          const std::string& public_key_path) {
  auto k = read_key(public_key_path, false);
  if (!k) return k.error();
  auto alg = algorithm_of(k->get(), public_key_path);
  if (!alg) return alg.error();
  if (signature.empty()) return make_error("table '" + t.id + "' v" + std::to_string(t.version) + ": no signature");
  const std::string content = canonical_content(t);
  MdCtx ctx(EVP_MD_CTX_new());
  if (!ctx || EVP_DigestVerifyInit(ctx.get(), nullptr, md_for(*alg), nullptr, k->get()) != 1)
    return make_error("verifying with '" + public_key_path + "' failed: " + openssl_error());
  const int rc = EVP_DigestVerify(ctx.get(), signature.data(), signature.size(),
                                  reinterpret_cast<const unsigned char*>(content.data()), content.size());
  ERR_clear_error();
  if (rc != 1)
    return make_error("table '" + t.id + "' v" + std::to_string(t.version) + ": signature does not verify with '" +
                      public_key_path + "'");
  return {};
}

Result<void> verify(const ControllerTable& t, const TableSignature& sig, const std::string& public_key_path) {
  const std::string what = "table '" + t.id + "' v" + std::to_string(t.version);
  if (sig.table_id != t.id) return make_error(what + ": signature is for table-id '" + sig.table_id + "'");
  if (sig.table_version != t.version)
    return make_error(what + ": signature is for table-version " + std::to_string(sig.table_version));
  const std::string digest = sha256_hex(canonical_content(t));
  if (sig.sha256 != digest)
    return make_error(what + ": signature sha256 " + sig.sha256 + " != content sha256 " + digest);
  auto id = key_id_of(public_key_path);
  if (!id) return id.error();
  if (sig.key_id != *id)
    return make_error(what + ": signed by key-id " + sig.key_id + ", but '" + public_key_path + "' has key-id " + *id);
  auto k = read_key(public_key_path, false);
  if (!k) return k.error();
  auto alg = algorithm_of(k->get(), public_key_path);
  if (!alg) return alg.error();
  if (*alg != sig.algorithm) return make_error(what + ": signature algorithm " + sig.algorithm + " but key is " + *alg);
  return verify_bytes(t, sig.signature, public_key_path);
}

std::string to_text(const TableSignature& s) {
  std::ostringstream o;
  o << "safescad-table-signature: 1\n"
    << "algorithm: " << s.algorithm << "\n"
    << "table-id: " << s.table_id << "\n"
    << "table-version: " << s.table_version << "\n"
    << "sha256: " << s.sha256 << "\n"
    << "key-id: " << s.key_id << "\n"
    << "signature: " << base64(s.signature) << "\n";
  return o.str();
}

Result<TableSignature> parse(std::string_view text, std::string_view source) {
  static const char* keys[] = {
      "safescad-table-signature", "algorithm", "table-id", "table-version", "sha256", "key-id", "signature"};
  std::istringstream in{std::string(text)};
  std::string line;
  TableSignature s;
  size_t k = 0;
  int lineno = 0;
  const std::string src(source);
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    const std::string at = src + ":" + std::to_string(lineno);
    if (k >= std::size(keys)) return make_error(at + ": unexpected line after 'signature'");
    const size_t colon = line.find(": ");
    if (colon == std::string::npos || line.substr(0, colon) != keys[k])
      return make_error(at + ": expected '" + keys[k] + ": ...', got '" + line + "'");
    const std::string v = line.substr(colon + 2);
    switch (k) {
      case 0:
        if (v != "1") return make_error(at + ": unsupported signature format version '" + v + "' (expected 1)");
        break;
      case 1:
        if (v != "ed25519" && v != "ecdsa-p256-sha256")
          return make_error(at + ": algorithm '" + v + "' is not ed25519 or ecdsa-p256-sha256");
        s.algorithm = v;
        break;
      case 2:
        s.table_id = v;
        break;
      case 3:
        try {
          size_t used = 0;
          const unsigned long n = std::stoul(v, &used);
          if (used != v.size() || n > 0xffffffffUL) throw std::out_of_range(v);
          s.table_version = static_cast<uint32_t>(n);
        } catch (const std::exception&) {
          return make_error(at + ": table-version '" + v + "' is not an unsigned 32-bit number");
        }
        break;
      case 4:
        if (v.size() != 64 || v.find_first_not_of("0123456789abcdef") != std::string::npos)
          return make_error(at + ": sha256 '" + v + "' is not 64 lower-case hex digits");
        s.sha256 = v;
        break;
      case 5:
        if (v.size() != 16 || v.find_first_not_of("0123456789abcdef") != std::string::npos)
          return make_error(at + ": key-id '" + v + "' is not 16 lower-case hex digits");
        s.key_id = v;
        break;
      case 6: {
        auto b = unbase64(v);
        if (!b || b->empty()) return make_error(at + ": signature is not base64");
        s.signature = std::move(*b);
        break;
      }
    }
    ++k;
  }
  if (k < std::size(keys)) return make_error(src + ": missing '" + keys[k] + ":' line");
  return s;
}

Result<TableSignature> load(const std::string& sig_path) {
  std::ifstream in(sig_path);
  if (!in) return make_error("cannot read signature '" + sig_path + "': " + std::strerror(errno));
  std::stringstream ss;
  ss << in.rdbuf();
  return parse(ss.str(), sig_path);
}

Result<void> save(const TableSignature& s, const std::string& sig_path) {
  const std::string tmp = sig_path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << to_text(s);
    if (!out) return make_error("cannot write '" + tmp + "': " + std::strerror(errno));
  }
  std::error_code ec;
  std::filesystem::rename(tmp, sig_path, ec);
  if (ec) return make_error("cannot rename '" + tmp + "' to '" + sig_path + "': " + ec.message());
  return {};
}

Result<ControllerTable> load_verified_table(const std::string& table_path, const std::string& public_key_path) {
  auto t = load_table_file(table_path);
  if (!t) return t.error();
  auto s = load(signature_path(table_path));
  if (!s) return s.error();
  if (auto r = verify(*t, *s, public_key_path); !r) return make_error(table_path + ": " + r.error().message);
  return t;
}

Result<TableSignature> verify_received(const ControllerTable& t, const std::vector<unsigned char>& signature,
                                       const std::string& claimed_key_id, const std::string& public_key_path) {
  const std::string what = "table '" + t.id + "' v" + std::to_string(t.version);
  if (signature.empty()) return make_error(what + " is unsigned (this planner requires signed tables)");
  auto k = read_key(public_key_path, false);
  if (!k) return k.error();
  auto id = key_id(k->get());
  if (!id) return id.error();
  // The key id is not trusted (anyone can write it); it only makes the refusal clearer.
  if (!claimed_key_id.empty() && claimed_key_id != *id)
    return make_error(what + " is signed by key-id " + claimed_key_id + ", this planner trusts key-id " + *id);
  if (auto r = verify_bytes(t, signature, public_key_path); !r) return r.error();
  auto alg = algorithm_of(k->get(), public_key_path);
  if (!alg) return alg.error();
  TableSignature s;
  s.algorithm = *alg;
  s.table_id = t.id;
  s.table_version = t.version;
  s.sha256 = sha256_hex(canonical_content(t));
  s.key_id = *id;
  s.signature = signature;
  return s;
}

}  // namespace safescad::signing
