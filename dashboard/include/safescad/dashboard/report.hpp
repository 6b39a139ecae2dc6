// Self-contained HTML reports: one file with its style sheet, scripts, data and pictures
// inline, and a Content-Security-Policy that lets the page fetch nothing (no network, no
// other file). The journey report draws a finished journey with the live view's own
// renderer (assets/view.js over the observer's JSON); the validation report draws
// safescad-validate's measured-against-predicted JSON. Data goes into the page as JSON in
// a non-executed script element (every '<', '>' and '&' escaped) and reaches the document
// only as text, so untrusted strings (table ids, signers, vehicle ids) cannot become markup.
#pragma once
#include <string>

#include <nlohmann/json.hpp>

#include "safescad/result.hpp"

namespace safescad::dashboard {

/// The journey report. `state`: Observer::snapshot() at the journey's end (with every
/// vehicle's series); `summary`: the launcher's summary of the same journey (or null);
/// `info`: what ran (journey_s, time_scale, analyser, seed, command line...; or null).
std::string journey_report_html(const nlohmann::json& state, const nlohmann::json& summary, const nlohmann::json& info);

/// The validation report from safescad-validate's JSON report (validation::to_json): per
/// objective the measured mean and interval beside the prediction, and the per-journey values.
std::string validation_report_html(const nlohmann::json& validation);

/// `json` as the text of a <script type="application/json"> element: '<', '>', '&' and
/// U+2028/U+2029 as \u escapes, so no content ends the element or starts a comment.
std::string json_for_script(const nlohmann::json& json);

/// The data a report page carries (the JSON of its report-data element), read back: for
/// tools and tests that check what a written report holds. An error names what is missing.
Result<nlohmann::json> report_data(const std::string& html);

/// Refuses a report path that cannot be written before any work is done: an existing
/// directory, a missing or unwritable parent directory, an existing unwritable file.
Result<void> check_report_path(const std::string& path);
/// Writes `html` to `path` (through PATH.tmp and a rename, so a reader never sees half a page).
Result<void> write_report(const std::string& path, const std::string& html);

}  // namespace safescad::dashboard
