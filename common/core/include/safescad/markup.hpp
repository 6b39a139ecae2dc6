#pragma once
// Escaping text for HTML and XML (the dashboard's reports, validate's SVG charts).
#include <string>
#include <string_view>

namespace safescad {

/// `s` with & < > " ' replaced by their character references: safe as element text and
/// inside a quoted attribute value, in HTML and in XML (SVG).
std::string markup_escape(std::string_view s);

}  // namespace safescad
