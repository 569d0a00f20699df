#include "xdmf.hpp"

#include "icepd/io/field_writer.hpp"

#include <charconv>
#include <sstream>

namespace icepd {

std::string format_double(double v) {
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 17);
  return std::string(buf, res.ptr);
}

namespace {

std::string xml_escape(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
    case '&':
      out += "&amp;";
      break;
    case '<':
      out += "&lt;";
      break;
    case '>':
      out += "&gt;";
      break;
    case '"':
      out += "&quot;";
      break;
    case '\'':
      out += "&apos;";
      break;
    default:
      out += c;
    }
  }
  return out;
}

} // namespace

std::string xdmf_text(const std::string& h5_reference, long global_rows,
                      const std::vector<XdmfSnapshot>& snapshots) {
  const std::string n = std::to_string(global_rows);
  const std::string h5 = xml_escape(h5_reference);
  std::ostringstream x;
  x << "<?xml version=\"1.0\" ?>\n"
    << "<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n"
    << "<Xdmf Version=\"3.0\">\n"
    << "  <Domain>\n"
    << "    <Grid Name=\"fields\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (const auto& snap : snapshots) {
    const std::string g = step_group_name(snap.step);
    x << "      <Grid Name=\"" << g << "\" GridType=\"Uniform\">\n"
      << "        <Time Value=\"" << format_double(snap.time) << "\"/>\n"
      << "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << n
      << "\" NodesPerElement=\"1\">\n"
      << "          <DataItem Dimensions=\"" << n
      << "\" NumberType=\"Int\" Precision=\"4\" Format=\"HDF\">" << h5
      << ":/connectivity</DataItem>\n"
      << "        </Topology>\n"
      << "        <Geometry GeometryType=\"XYZ\">\n"
      << "          <DataItem Dimensions=\"" << n
      << " 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << h5
      << ":/position</DataItem>\n"
      << "        </Geometry>\n"
      << "        <Attribute Name=\"body\" AttributeType=\"Scalar\" Center=\"Node\">\n"
      << "          <DataItem Dimensions=\"" << n
      << "\" NumberType=\"Int\" Precision=\"4\" Format=\"HDF\">" << h5 << ":/body</DataItem>\n"
      << "        </Attribute>\n";
    for (const auto& [name, comps] : snap.fields) {
      const std::string ename = xml_escape(name);
      x << "        <Attribute Name=\"" << ename << "\" AttributeType=\""
        << (comps == 1 ? "Scalar" : "Vector") << "\" Center=\"Node\">\n"
        << "          <DataItem Dimensions=\"" << n << (comps == 1 ? "" : " 3")
        << "\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << h5 << ":/" << g << "/"
        << ename << "</DataItem>\n"
        << "        </Attribute>\n";
    }
    x << "      </Grid>\n";
  }
  x << "    </Grid>\n"
    << "  </Domain>\n"
    << "</Xdmf>\n";
  return x.str();
}

} // namespace icepd
