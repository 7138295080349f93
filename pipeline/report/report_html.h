// The report as one self-contained HTML page: tables and SVG plots written here, the 3D view as
// the viewer script built into the program (viewer/viewer.js with three.js) and the data it
// draws as base64 arrays. No file or network is needed to open it.
#pragma once

#include <string>

#include "pipeline/report/report_data.h"

namespace s2m::report {

// The bundled 3D viewer script; "" when the program was built without it (no npm at build time).
const char* viewer_script();

// The whole page. `viewer` is the viewer script to embed ("" leaves the 3D view out and says so).
// Opening the page with the address ending in #nodata draws the same page without any data in
// its plots and 3D view: the reference a browser test compares against.
std::string render_report_html(const ReportData& data, const std::string& viewer);

// Base64 of raw bytes (the typed arrays the viewer decodes).
std::string base64(const void* data, size_t bytes);

// Text made safe inside HTML elements and attribute values.
std::string html_escape(const std::string& text);

}  // namespace s2m::report
