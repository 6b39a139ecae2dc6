#include "safescad/dds_config.hpp"

#include "safescad/config.hpp"

#include <arpa/inet.h>
#include <net/if.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <tinyxml2.h>

namespace safescad::ddsconfig {
namespace {

using tinyxml2::XMLElement;

bool ieq(std::string_view a, std::string_view b) {
  return a.size() == b.size() &&
         std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) { return std::tolower(x) == std::tolower(y); });
}

std::string trim(std::string_view s) {
  size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return std::string(s.substr(b, e - b));
}

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// One source of the URI list, normalised for tinyxml2.
struct Source {
  std::string name;  // "file:///x.xml" or "inline XML #k"
  std::string text;  // XML with Cyclone's "</>" short closing tags spelt out
  bool is_file = false;
};

// Cyclone's XML accepts "</>" as the closing tag of the innermost open element;
// tinyxml2 does not. Rewrites them (line numbers are kept: no newlines are added) and,
// when stop_at_root_end, stops after the root element closes (inline items of the URI
// list follow each other). Returns the number of input characters consumed.
Result<size_t> normalise(std::string_view in, std::string& out, bool stop_at_root_end, const std::string& where) {
  std::vector<std::string> open;
  bool seen_root = false;
  size_t i = 0;
  int line = 1;
  auto fail = [&](const std::string& what) { return make_error(where + ":" + std::to_string(line) + ": " + what); };
  while (i < in.size()) {
    const char c = in[i];
    if (c != '<') {
      if (c == '\n') ++line;
      out += c;
      ++i;
      continue;
    }
    auto copy_until = [&](std::string_view end) -> Result<void> {
      const size_t e = in.find(end, i);
      if (e == std::string_view::npos) return fail("unterminated markup (no '" + std::string(end) + "')");
      const size_t stop = e + end.size();
      for (size_t k = i; k < stop; ++k) line += in[k] == '\n';
      out.append(in.substr(i, stop - i));
      i = stop;
      return {};
    };
    if (in.substr(i, 4) == "<!--") {
      if (auto r = copy_until("-->"); !r) return r.error();
    } else if (in.substr(i, 9) == "<![CDATA[") {
      if (auto r = copy_until("]]>"); !r) return r.error();
    } else if (in.substr(i, 2) == "<?" || in.substr(i, 2) == "<!") {
      if (auto r = copy_until(">"); !r) return r.error();
    } else if (in.substr(i, 3) == "</>") {
      if (open.empty()) return fail("'</>' closes no open element");
      out += "</" + open.back() + ">";
      open.pop_back();
      i += 3;
    } else if (in.substr(i, 2) == "</") {
      const size_t e = in.find('>', i);
      if (e == std::string_view::npos) return fail("unterminated closing tag");
      const std::string name = trim(in.substr(i + 2, e - i - 2));
      if (open.empty() || !ieq(open.back(), name))
        return fail("closing tag </" + name + "> does not match " +
                    (open.empty() ? std::string("any open element") : "<" + open.back() + ">"));
      open.pop_back();
      out.append(in.substr(i, e + 1 - i));
      i = e + 1;
    } else {
      // Start tag: name, attributes (quoted values may hold '>' or '/'), maybe "/>".
      size_t k = i + 1;
      while (k < in.size() && !std::isspace(static_cast<unsigned char>(in[k])) && in[k] != '>' && in[k] != '/') ++k;
      const std::string name(in.substr(i + 1, k - i - 1));
      if (name.empty()) return fail("'<' not followed by an element name");
      char quote = 0;
      for (; k < in.size(); ++k) {
        if (quote) {
          if (in[k] == quote) quote = 0;
        } else if (in[k] == '"' || in[k] == '\'') {
          quote = in[k];
        } else if (in[k] == '>') {
          break;
        }
      }
      if (k >= in.size()) return fail("unterminated start tag <" + name + ">");
      const bool empty = in[k - 1] == '/';
      for (size_t j = i; j <= k; ++j) line += in[j] == '\n';
      out.append(in.substr(i, k + 1 - i));
      i = k + 1;
      seen_root = true;
      if (!empty) open.push_back(name);
    }
    if (stop_at_root_end && seen_root && open.empty()) return i;
  }
  if (!open.empty()) return fail("element <" + open.back() + "> is never closed");
  return i;
}

// ---- value checks --------------------------------------------------------------

bool is_uint(const std::string& s, long max) {
  if (s.empty() || s.size() > 9 ||
      !std::all_of(s.begin(), s.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); }))
    return false;
  return std::stol(s) <= max;
}

bool is_bool(const std::string& s) { return ieq(s, "true") || ieq(s, "false"); }

// Cyclone durations: "inf" or a number followed by a unit (ns, us, ms, s, min, hr, day).
std::optional<double> duration_s(const std::string& s) {
  if (ieq(s, "inf")) return 1e300;
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if (end == s.c_str() || errno) return std::nullopt;
  const std::string unit = lower(trim(end));
  static const std::pair<const char*, double> units[] = {{"ns", 1e-9}, {"us", 1e-6}, {"ms", 1e-3},  {"s", 1},
                                                         {"min", 60},  {"hr", 3600}, {"day", 86400}};
  for (const auto& [u, f] : units)
    if (unit == u) return v * f;
  return std::nullopt;
}

bool valid_ip(const std::string& s) {
  unsigned char buf[16];
  return inet_pton(AF_INET, s.c_str(), buf) == 1 || inet_pton(AF_INET6, s.c_str(), buf) == 1;
}

// Peer: IPv4[:port], [IPv6][:port], hostname[:port]. Returns a problem or empty.
std::string check_peer(const std::string& a) {
  if (a.empty()) return "empty address";
  std::string host = a, port;
  if (a.front() == '[') {
    const size_t e = a.find(']');
    if (e == std::string::npos) return "'" + a + "' opens '[' without ']'";
    host = a.substr(1, e - 1);
    if (e + 1 < a.size()) {
      if (a[e + 1] != ':') return "'" + a + "': expected ':port' after ']'";
      port = a.substr(e + 2);
    }
    if (!valid_ip(host)) return "'" + host + "' is not an IPv6 address";
  } else if (std::count(a.begin(), a.end(), ':') == 1) {
    host = a.substr(0, a.find(':'));
    port = a.substr(a.find(':') + 1);
  } else if (std::count(a.begin(), a.end(), ':') > 1) {
    return valid_ip(a) ? "" : "'" + a + "' is not an IPv6 address";
  }
  if (!port.empty() && !is_uint(port, 65535)) return "port '" + port + "' is not in 0..65535";
  const bool numeric = std::all_of(host.begin(), host.end(),
                                   [](char c) { return std::isdigit(static_cast<unsigned char>(c)) || c == '.'; });
  if (numeric && !valid_ip(host)) return "'" + host + "' is not an IPv4 address";
  if (!numeric && host.find_first_of(" \t/\\,;") != std::string::npos) return "'" + host + "' is not a host name";
  return "";
}

// ---- the schema subset we check (element names are case-insensitive in Cyclone) --

const std::set<std::string> kDomainChildren = {"compatibility", "discovery", "general",      "internal", "partitioning",
                                               "ssl",           "security",  "sharedmemory", "sizing",   "tcp",
                                               "threadpool",    "threads",   "tracing"};
const std::set<std::string> kGeneralChildren = {"allowmulticast",
                                                "dontroute",
                                                "enablemulticastloopback",
                                                "entityautonaming",
                                                "externalnetworkaddress",
                                                "externalnetworkmask",
                                                "fragmentsize",
                                                "interfaces",
                                                "maxmessagesize",
                                                "maxrexmitmessagesize",
                                                "multicastrecvnetworkinterfaceaddresses",
                                                "multicasttimetolive",
                                                "networkinterfaceaddress",
                                                "redundantnetworking",
                                                "transport",
                                                "useipv6"};
const std::set<std::string> kDiscoveryChildren = {"dsgraceperiod",
                                                  "defaultmulticastaddress",
                                                  "enabletopicdiscoveryendpoints",
                                                  "externaldomainid",
                                                  "leaseduration",
                                                  "maxautoparticipantindex",
                                                  "participantindex",
                                                  "peers",
                                                  "ports",
                                                  "spdpinterval",
                                                  "spdpmulticastaddress",
                                                  "tag"};
const std::set<std::string> kSecurityChildren = {"authentication", "accesscontrol", "cryptographic"};
const std::set<std::string> kAuthChildren = {"identityca",         "identitycertificate",   "privatekey", "password",
                                             "trustedcadirectory", "includeoptionalfields", "crl",        "library"};
const std::set<std::string> kAccessChildren = {"governance", "permissions", "permissionsca", "library"};
const std::set<std::string> kNetworkInterfaceAttrs = {"address",          "autodetermine",     "multicast", "name",
                                                      "prefer_multicast", "presence_required", "priority"};

std::string join(const std::vector<std::string>& v, const char* sep = ",") {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

std::string names_of(const std::set<std::string>& s) {
  return join(std::vector<std::string>(s.begin(), s.end()), ", ");
}

struct SecurityRefs {
  std::map<std::string, std::pair<std::string, std::string>> files;  // key -> (value, "source:line")
  bool authentication = false, access_control = false;
  std::string where;
};

class Checker {
 public:
  Checker(const CheckOptions& o, const EnvLookup& env) : opt_(o), env_(env) {}

  Result<void> source(const Source& s) {
    tinyxml2::XMLDocument doc;
    if (doc.Parse(s.text.data(), s.text.size()) != tinyxml2::XML_SUCCESS)
      return make_error(s.name + ":" + std::to_string(doc.ErrorLineNum()) + ": malformed XML: " + doc.ErrorStr());
    const XMLElement* root = doc.RootElement();
    if (!root) return make_error(s.name + ": no XML element");
    src_ = &s;
    const std::string rn = lower(root->Name());
    if (rn == "cyclonedds") {
      bool any_domain = false;
      for (const XMLElement* e = root->FirstChildElement(); e; e = e->NextSiblingElement()) {
        if (ieq(e->Name(), "Domain")) {
          any_domain = true;
          if (auto r = domain(e); !r) return r;
        } else {
          return fail(e, "unknown element <" + std::string(e->Name()) + "> under <CycloneDDS> (expected <Domain>)");
        }
      }
      if (!any_domain) return fail(root, "<CycloneDDS> has no <Domain> element");
    } else if (rn == "domain") {
      if (auto r = domain(root); !r) return r;
    } else if (kDomainChildren.count(rn)) {
      // A fragment such as "<Tracing>...</Tracing>": Cyclone reads it as if inside <Domain id="any">.
      domains_seen_.push_back("any");
      ++applicable_;
      if (auto r = domain_child(root); !r) return r;
    } else {
      return fail(root, "root element <" + std::string(root->Name()) +
                            "> is not <CycloneDDS>, <Domain> or a child of <Domain> (" + names_of(kDomainChildren) +
                            ")");
    }
    return {};
  }

  Result<Summary> finish(Summary sum) {
    if (!domains_seen_.empty() && applicable_ == 0)
      return make_error(join(sum.sources) + ": no <Domain> applies to domain " + std::to_string(opt_.domain) +
                        " (ids present: " + join(domains_seen_) + "); Cyclone would silently use its defaults");
    sum.interfaces = interfaces_;
    sum.peers = peers_;
    if (!multicast_.empty()) sum.multicast = multicast_;
    if (!pindex_.empty()) sum.participant_index = pindex_;
    sum.shared_memory = shm_;
    const bool multicast_off = ieq(sum.multicast, "false");
    if (multicast_off && peers_.empty())
      return make_error(multicast_where_ +
                        ": AllowMulticast is false but no <Discovery><Peers><Peer> is configured: "
                        "participants cannot discover each other");
    if (multicast_off && !peers_.empty() &&
        (ieq(sum.participant_index, "none") || ieq(sum.participant_index, "default")))
      return make_error(multicast_where_ + ": AllowMulticast is false with unicast peers, but ParticipantIndex is '" +
                        sum.participant_index + "': unicast discovery needs ParticipantIndex auto (or a number)");
    if (shm_ && !opt_.allow_shared_memory)
      return make_error(shm_where_ +
                        ": SharedMemory is enabled: participant creation blocks for ever without the iceoryx "
                        "RouDi daemon; it is off by default and must be allowed explicitly");
    if (security_.has_value()) {
      const SecurityRefs& s = *security_;
      if (!s.authentication) return make_error(s.where + ": <Security> without <Authentication>");
      if (!s.access_control) return make_error(s.where + ": <Security> without <AccessControl>");
      for (const char* k :
           {"identityca", "identitycertificate", "privatekey", "governance", "permissions", "permissionsca"}) {
        const auto it = s.files.find(k);
        if (it == s.files.end()) return make_error(s.where + ": <Security> lacks <" + std::string(k) + ">");
        if (opt_.check_security_files)
          if (auto r = security_file(k, it->second.first, it->second.second); !r) return r.error();
      }
      sum.security = true;
      sum.identity_certificate = s.files.at("identitycertificate").first;
    }
    return sum;
  }

 private:
  Error fail(const XMLElement* e, const std::string& what) const {
    return make_error(src_->name + ":" + std::to_string(e->GetLineNum()) + ": " + what);
  }
  std::string at(const XMLElement* e) const { return src_->name + ":" + std::to_string(e->GetLineNum()); }

  // Element text, with ${...} expanded for file sources (inline XML was expanded as part of the URI).
  Result<std::string> text(const XMLElement* e) const {
    const char* t = e->GetText();
    const std::string raw = trim(t ? t : "");
    if (!src_->is_file) return raw;
    return expand(raw, env_, opt_.domain, at(e));
  }
  Result<std::string> attr(const XMLElement* e, const char* name) const {
    const char* a = nullptr;
    for (const tinyxml2::XMLAttribute* x = e->FirstAttribute(); x; x = x->Next())
      if (ieq(x->Name(), name)) a = x->Value();
    if (!a) return make_error("");
    if (!src_->is_file) return std::string(a);
    return expand(a, env_, opt_.domain, at(e));
  }
  bool has_attr(const XMLElement* e, const char* name) const {
    for (const tinyxml2::XMLAttribute* x = e->FirstAttribute(); x; x = x->Next())
      if (ieq(x->Name(), name)) return true;
    return false;
  }

  Result<void> children_in(const XMLElement* parent, const std::set<std::string>& allowed) const {
    for (const XMLElement* c = parent->FirstChildElement(); c; c = c->NextSiblingElement())
      if (!allowed.count(lower(c->Name())))
        return fail(c, "unknown element <" + std::string(c->Name()) + "> in <" + parent->Name() +
                           "> (known: " + names_of(allowed) + ")");
    return {};
  }

  Result<void> domain(const XMLElement* d) {
    std::string id = "any";
    if (has_attr(d, "id")) {
      auto v = attr(d, "id");
      if (!v) return v.error();
      id = trim(*v);
      if (!ieq(id, "any") && !is_uint(id, 230))
        return fail(d, "<Domain id=\"" + id + "\">: id must be 'any' or a number in 0..230");
    }
    domains_seen_.push_back(id);
    if (!ieq(id, "any") && std::stoul(id) != opt_.domain) return {};  // not ours: Cyclone ignores it
    ++applicable_;
    for (const XMLElement* c = d->FirstChildElement(); c; c = c->NextSiblingElement()) {
      if (ieq(c->Name(), "Id")) continue;  // deprecated spelling of the id attribute
      if (!kDomainChildren.count(lower(c->Name())))
        return fail(c, "unknown element <" + std::string(c->Name()) +
                           "> in <Domain> (known: " + names_of(kDomainChildren) + ")");
      if (auto r = domain_child(c); !r) return r;
    }
    return {};
  }

  Result<void> domain_child(const XMLElement* c) {
    const std::string n = lower(c->Name());
    if (n == "general") return general(c);
    if (n == "discovery") return discovery(c);
    if (n == "security") return security(c);
    if (n == "sharedmemory") return shared_memory(c);
    if (n == "tracing") return tracing(c);
    return {};  // other sections are passed to Cyclone unchecked
  }

  Result<void> general(const XMLElement* g) {
    if (auto r = children_in(g, kGeneralChildren); !r) return r;
    for (const XMLElement* c = g->FirstChildElement(); c; c = c->NextSiblingElement()) {
      const std::string n = lower(c->Name());
      auto v = text(c);
      if (!v) return v.error();
      if (n == "allowmulticast") {
        std::stringstream ss(*v);
        std::string part;
        bool any = false;
        while (std::getline(ss, part, ',')) {
          part = lower(trim(part));
          any = true;
          if (part != "false" && part != "true" && part != "default" && part != "spdp" && part != "asm" &&
              part != "ssm")
            return fail(c, "AllowMulticast '" + *v + "': each item must be false, true, default, spdp, asm or ssm");
        }
        if (!any) return fail(c, "AllowMulticast is empty");
        multicast_ = *v;
        multicast_where_ = at(c);
      } else if (n == "dontroute" || n == "enablemulticastloopback") {
        if (!is_bool(*v)) return fail(c, std::string(c->Name()) + " '" + *v + "' must be true or false");
      } else if (n == "useipv6") {
        if (!is_bool(*v) && !ieq(*v, "default")) return fail(c, "UseIPv6 '" + *v + "' must be true, false or default");
      } else if (n == "transport") {
        static const char* ok[] = {"default", "udp", "udp6", "tcp", "tcp6", "raweth"};
        if (std::none_of(std::begin(ok), std::end(ok), [&](const char* x) { return ieq(*v, x); }))
          return fail(c, "Transport '" + *v + "' must be one of default, udp, udp6, tcp, tcp6, raweth");
      } else if (n == "interfaces") {
        if (auto r = interfaces(c); !r) return r;
      } else if (n == "networkinterfaceaddress") {
        if (!v->empty() && !ieq(*v, "auto")) interfaces_.push_back(*v);
      }
    }
    return {};
  }

  Result<void> interfaces(const XMLElement* ifs) {
    for (const XMLElement* c = ifs->FirstChildElement(); c; c = c->NextSiblingElement()) {
      if (!ieq(c->Name(), "NetworkInterface"))
        return fail(c,
                    "unknown element <" + std::string(c->Name()) + "> in <Interfaces> (expected <NetworkInterface>)");
      for (const tinyxml2::XMLAttribute* a = c->FirstAttribute(); a; a = a->Next())
        if (!kNetworkInterfaceAttrs.count(lower(a->Name())))
          return fail(c, "unknown attribute '" + std::string(a->Name()) +
                             "' of <NetworkInterface> (known: " + names_of(kNetworkInterfaceAttrs) + ")");
      std::string name, address, autodet;
      if (auto v = attr(c, "name"); v)
        name = trim(*v);
      else if (!v.error().message.empty())
        return v.error();
      if (auto v = attr(c, "address"); v)
        address = trim(*v);
      else if (!v.error().message.empty())
        return v.error();
      if (auto v = attr(c, "autodetermine"); v)
        autodet = trim(*v);
      else if (!v.error().message.empty())
        return v.error();
      bool required = true;
      if (auto v = attr(c, "presence_required"); v) {
        if (!is_bool(trim(*v))) return fail(c, "presence_required '" + *v + "' must be true or false");
        required = ieq(trim(*v), "true");
      }
      if (!autodet.empty() && !is_bool(autodet))
        return fail(c, "autodetermine '" + autodet + "' must be true or false");
      if (name.empty() && address.empty() && !ieq(autodet, "true"))
        return fail(c, "<NetworkInterface> needs a non-empty name or address (or autodetermine=\"true\")");
      if (!address.empty() && !valid_ip(address))
        return fail(c, "<NetworkInterface address=\"" + address + "\">: not an IPv4 or IPv6 address");
      if (!name.empty() && required && opt_.require_interfaces_present && if_nametoindex(name.c_str()) == 0)
        return fail(c, "network interface '" + name + "' does not exist on this host (see `ip link`)");
      interfaces_.push_back(!name.empty() ? name : !address.empty() ? address : "autodetermine");
    }
    return {};
  }

  Result<void> discovery(const XMLElement* d) {
    if (auto r = children_in(d, kDiscoveryChildren); !r) return r;
    for (const XMLElement* c = d->FirstChildElement(); c; c = c->NextSiblingElement()) {
      const std::string n = lower(c->Name());
      if (n == "peers") {
        for (const XMLElement* p = c->FirstChildElement(); p; p = p->NextSiblingElement()) {
          if (!ieq(p->Name(), "Peer"))
            return fail(p, "unknown element <" + std::string(p->Name()) + "> in <Peers> (expected <Peer>)");
          auto a = attr(p, "address");
          if (!a && !a.error().message.empty()) return a.error();
          if (!a) return fail(p, "<Peer> without an address attribute");
          const std::string addr = trim(*a);
          if (const std::string bad = check_peer(addr); !bad.empty())
            return fail(p, "<Peer address=\"" + addr + "\">: " + bad);
          peers_.push_back(addr);
        }
        continue;
      }
      auto v = text(c);
      if (!v) return v.error();
      if (n == "participantindex") {
        if (!ieq(*v, "auto") && !ieq(*v, "none") && !ieq(*v, "default") && !is_uint(*v, 120))
          return fail(c, "ParticipantIndex '" + *v + "' must be auto, none, default or a number in 0..120");
        pindex_ = *v;
      } else if (n == "maxautoparticipantindex") {
        if (!is_uint(*v, 120)) return fail(c, "MaxAutoParticipantIndex '" + *v + "' must be a number in 0..120");
      } else if (n == "leaseduration" || n == "spdpinterval" || n == "dsgraceperiod") {
        const auto s = duration_s(*v);
        if (!s) return fail(c, std::string(c->Name()) + " '" + *v + "' is not a duration (e.g. 10 s, 500 ms, inf)");
        if (*s <= 0 && n != "dsgraceperiod") return fail(c, std::string(c->Name()) + " '" + *v + "' must be positive");
      }
    }
    return {};
  }

  Result<void> security(const XMLElement* s) {
    if (auto r = children_in(s, kSecurityChildren); !r) return r;
    SecurityRefs refs = security_.value_or(SecurityRefs{});
    refs.where = at(s);
    for (const XMLElement* c = s->FirstChildElement(); c; c = c->NextSiblingElement()) {
      const std::string n = lower(c->Name());
      if (n == "cryptographic") continue;
      const auto& allowed = n == "authentication" ? kAuthChildren : kAccessChildren;
      if (auto r = children_in(c, allowed); !r) return r;
      (n == "authentication" ? refs.authentication : refs.access_control) = true;
      for (const XMLElement* f = c->FirstChildElement(); f; f = f->NextSiblingElement()) {
        const std::string fn = lower(f->Name());
        if (fn == "library" || fn == "password" || fn == "includeoptionalfields" || fn == "trustedcadirectory" ||
            fn == "crl")
          continue;
        auto v = text(f);
        if (!v) return v.error();
        if (v->empty()) return fail(f, "<" + std::string(f->Name()) + "> is empty");
        refs.files[fn] = {*v, at(f)};
      }
    }
    security_ = refs;
    return {};
  }

  Result<void> shared_memory(const XMLElement* s) {
    for (const XMLElement* c = s->FirstChildElement(); c; c = c->NextSiblingElement())
      if (ieq(c->Name(), "Enable")) {
        auto v = text(c);
        if (!v) return v.error();
        if (!is_bool(*v) && !ieq(*v, "default"))
          return fail(c, "SharedMemory/Enable '" + *v + "' must be true or false");
        shm_ = ieq(*v, "true");
        shm_where_ = at(c);
      }
    return {};
  }

  Result<void> tracing(const XMLElement* t) {
    for (const XMLElement* c = t->FirstChildElement(); c; c = c->NextSiblingElement())
      if (ieq(c->Name(), "Verbosity")) {
        auto v = text(c);
        if (!v) return v.error();
        static const char* ok[] = {"none", "severe", "warning", "info", "config", "fine", "finer", "finest"};
        if (std::none_of(std::begin(ok), std::end(ok), [&](const char* x) { return ieq(*v, x); }))
          return fail(
              c, "Tracing/Verbosity '" + *v + "' must be none, severe, warning, info, config, fine, finer or finest");
      }
    return {};
  }

  // "file:PATH" (or a plain path), "data:,..." inline, "pkcs11:" (not checked).
  Result<void> security_file(const std::string& key, const std::string& value, const std::string& where) const {
    if (value.rfind("data:,", 0) == 0 || value.rfind("pkcs11:", 0) == 0) return {};
    std::string path = value.rfind("file:", 0) == 0 ? value.substr(5) : value;
    if (path.rfind("//", 0) == 0) path = path.substr(2);
    if (const std::string why = unreadable_reason(path); !why.empty())
      return make_error(where + ": <" + key + "> file '" + path + "' cannot be read: " + why);
    std::ifstream in(path, std::ios::binary);
    if (!in) return make_error(where + ": <" + key + "> file '" + path + "' cannot be read: " + std::strerror(errno));
    std::string head(4096, '\0');
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<size_t>(in.gcount()));
    const bool signed_doc = key == "governance" || key == "permissions";
    if (signed_doc
            ? head.find("MIME-Version") == std::string::npos && head.find("-----BEGIN PKCS7") == std::string::npos
            : head.find("-----BEGIN") == std::string::npos)
      return make_error(where + ": <" + key + "> file '" + path + "' is not " +
                        (signed_doc ? "an S/MIME-signed document (openssl smime -sign)" : "PEM (no -----BEGIN line)"));
    return {};
  }

  const CheckOptions& opt_;
  const EnvLookup& env_;
  const Source* src_ = nullptr;
  std::vector<std::string> domains_seen_;
  int applicable_ = 0;
  std::vector<std::string> interfaces_, peers_;
  std::string multicast_, multicast_where_ = "CYCLONEDDS_URI", pindex_, shm_where_;
  bool shm_ = false;
  std::optional<SecurityRefs> security_;
};

}  // namespace

EnvLookup process_env() {
  return [](const std::string& name) -> std::optional<std::string> {
    const char* v = std::getenv(name.c_str());
    if (!v) return std::nullopt;
    return std::string(v);
  };
}

Result<std::string> expand(std::string_view text, const EnvLookup& env, uint32_t domain, std::string_view where) {
  std::string out;
  size_t i = 0;
  while (i < text.size()) {
    if (text[i] != '$' || i + 1 >= text.size() || text[i + 1] != '{') {
      out += text[i++];
      continue;
    }
    // Find the matching '}' (the alternative may itself hold ${...}).
    size_t depth = 1, k = i + 2;
    for (; k < text.size() && depth; ++k) {
      if (text[k] == '{')
        ++depth;
      else if (text[k] == '}')
        --depth;
    }
    if (depth) return make_error(std::string(where) + ": unterminated '${' in '" + std::string(text) + "'");
    const std::string_view body = text.substr(i + 2, k - 1 - (i + 2));
    size_t n = 0;
    while (n < body.size() && (std::isalnum(static_cast<unsigned char>(body[n])) || body[n] == '_')) ++n;
    const std::string name(body.substr(0, n));
    if (name.empty()) return make_error(std::string(where) + ": '${" + std::string(body) + "}' names no variable");
    std::optional<std::string> val =
        name == "CYCLONEDDS_DOMAIN_ID" ? std::optional<std::string>(std::to_string(domain)) : env(name);
    const std::string_view rest = body.substr(n);
    const bool set = val.has_value() && !val->empty();
    if (rest.empty()) {
      out += val.value_or("");
    } else if (rest.size() >= 2 && rest[0] == ':' && (rest[1] == '-' || rest[1] == '+' || rest[1] == '?')) {
      auto alt = expand(rest.substr(2), env, domain, where);
      if (!alt) return alt;
      if (rest[1] == '-')
        out += set ? *val : *alt;
      else if (rest[1] == '+')
        out += set ? *alt : "";
      else if (set)
        out += *val;
      else
        return make_error(std::string(where) + ": ${" + name + "} is not set: " + *alt);
    } else {
      return make_error(std::string(where) + ": '${" + std::string(body) +
                        "}': expected ${NAME}, ${NAME:-default}, ${NAME:+alt} or ${NAME:?message}");
    }
    i = k;
  }
  return out;
}

std::string Summary::describe() const {
  std::ostringstream o;
  o << "DDS config " << (sources.empty() ? std::string("Cyclone defaults (CYCLONEDDS_URI unset)") : join(sources))
    << ": interfaces " << (interfaces.empty() ? std::string("auto") : join(interfaces)) << "; multicast " << multicast
    << "; peers " << (peers.empty() ? std::string("none") : join(peers)) << "; participant index " << participant_index
    << "; security " << (security ? "on (identity " + identity_certificate + ")" : std::string("off"))
    << "; shared memory " << (shared_memory ? "on" : "off");
  return o.str();
}

Result<Summary> check_uri(std::string_view uri_raw, const CheckOptions& opt, const EnvLookup& env) {
  Summary sum;
  auto uri = expand(uri_raw, env, opt.domain, "CYCLONEDDS_URI");
  if (!uri) return uri.error();
  std::vector<Source> sources;
  const std::string& u = *uri;
  size_t i = 0;
  int inline_count = 0;
  while (i < u.size()) {
    if (std::isspace(static_cast<unsigned char>(u[i])) || u[i] == ',') {
      ++i;
      continue;
    }
    Source s;
    if (u[i] == '<') {
      s.name = "CYCLONEDDS_URI inline XML #" + std::to_string(++inline_count);
      auto used = normalise(std::string_view(u).substr(i), s.text, true, s.name);
      if (!used) return used.error();
      i += *used;
    } else {
      const size_t e = u.find(',', i);
      const std::string item = trim(std::string_view(u).substr(i, e == std::string::npos ? std::string::npos : e - i));
      i = e == std::string::npos ? u.size() : e + 1;
      std::string path = item;
      if (path.rfind("file://", 0) == 0)
        path = path.substr(7);
      else if (path.find("://") != std::string::npos)
        return make_error("CYCLONEDDS_URI item '" + item + "': only file:// URIs, paths and inline XML are supported");
      s.name = "file://" + path;
      s.is_file = true;
      if (const std::string why = unreadable_reason(path); !why.empty())
        return make_error("CYCLONEDDS_URI item '" + item + "': cannot read '" + path + "': " + why);
      std::ifstream in(path);
      if (!in)
        return make_error("CYCLONEDDS_URI item '" + item + "': cannot read '" + path + "': " + std::strerror(errno));
      std::stringstream ss;
      ss << in.rdbuf();
      auto used = normalise(ss.str(), s.text, false, s.name);
      if (!used) return used.error();
    }
    sources.push_back(std::move(s));
  }
  Checker chk(opt, env);
  for (const auto& s : sources) {
    if (auto r = chk.source(s); !r) return r.error();
    sum.sources.push_back(s.name);
  }
  if (sources.empty()) {  // Cyclone defaults
    const auto req = env(kRequireConfigVariable);
    if (req && !req->empty() && *req != "0")
      return make_error(std::string("CYCLONEDDS_URI names no configuration, and ") + kRequireConfigVariable + "=" +
                        *req +
                        " refuses Cyclone's defaults (multicast on the machine's default interface; "
                        "scripts/test.sh sets it for every test): set CYCLONEDDS_URI, e.g. to the loopback profile "
                        "deploy/cyclonedds/loopback.xml");
    return sum;
  }
  return chk.finish(std::move(sum));
}

Result<Summary> check_environment(const CheckOptions& opt) {
  const char* uri = std::getenv("CYCLONEDDS_URI");
  return check_uri(uri ? uri : "", opt, process_env());
}

}  // namespace safescad::ddsconfig
