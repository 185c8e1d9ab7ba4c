// The command line: one table of options bound to Settings fields. Help text, the --verbose echo and the
// report's "settings" are all printed from this table and the default Settings, so they cannot disagree
// with the code (after OpenVDB's vdb_render).
#include "options.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace felt {

namespace {

enum class Kind { Int, UInt64, Float, Double, Flag, Vec3, Color, Text, Choice };

struct Option {
    const char* name;      // without the leading --
    const char* metavar;
    const char* help;
    Kind kind;
    void* (*ref)(Settings&);  // the bound field
    std::vector<std::string> choices = {};
    bool flagValue = false;   // Flag: the value the flag sets
};

template <class T> T& field(Settings& s, const Option& o) { return *static_cast<T*>(o.ref(s)); }

#define FIELD(expr) [](Settings& s) -> void* { return &(expr); }

const std::vector<Option>& table() {
    static const std::vector<Option> t = {
        {"seed", "N", "random seed; the same seed gives identical output at any thread count", Kind::UInt64, FIELD(s.seed)},
        {"threads", "N", "worker threads (0: all cores)", Kind::Int, FIELD(s.threads)},
        {"undirected", "N", "undirected layers, Eq. 3 (the felt's fuzzy base)", Kind::Int, FIELD(s.fibers.undirectedLayers)},
        {"directed", "N", "directed layers on top, Eq. 4 (strands follow image edges)", Kind::Int, FIELD(s.fibers.directedLayers)},
        {"segments", "N", "segments per strand", Kind::Int, FIELD(s.fibers.segments)},
        {"sigma", "X", "Eq. 2 standard deviation of each segment from the strand direction", Kind::Float, FIELD(s.fibers.sigma)},
        {"opacity", "X", "strand opacity (the paper's \"transparency\"), 0..1", Kind::Float, FIELD(s.fibers.opacity)},
        {"alpha", "X", "Eq. 3/4 weight of the in-plane uniform term", Kind::Float, FIELD(s.fibers.alpha)},
        {"beta", "X", "Eq. 3/4 weight of the z uniform term", Kind::Float, FIELD(s.fibers.beta)},
        {"scale", "N", "output pixels per input pixel (4: 256x256 in -> 1024x1024 felt)", Kind::Int, FIELD(s.fibers.scale)},
        {"segment-length", "X", "segment length, in output pixels", Kind::Float, FIELD(s.fibers.segmentLength)},
        {"layer-spacing", "X", "distance between layers, in output pixels", Kind::Float, FIELD(s.fibers.layerSpacing)},
        {"size", "M", "physical size of the longer side, metres", Kind::Float, FIELD(s.fibers.size)},
        {"light", "X,Y,Z", "direction toward the light (world: +Y up, +Z toward the viewer)", Kind::Vec3, FIELD(s.shadow.lightDir)},
        {"ambient", "R,G,B", "ambient light colour, Eq. 5", Kind::Vec3, FIELD(s.light.ambient)},
        {"diffuse", "R,G,B", "diffuse light colour, Eq. 5", Kind::Vec3, FIELD(s.light.diffuse)},
        {"voxel", "X", "shadow grid cell size, in output pixels", Kind::Float, FIELD(s.shadow.voxelSize)},
        {"density-scale", "X", "f of Eq. 1: a strand's absorbing width, in output pixels", Kind::Float, FIELD(s.shadow.densityScale)},
        {"no-shadow", "", "no self-shadowing, T = 1 (the paper's Fig. 14 comparison)", Kind::Flag, FIELD(s.shadow.enabled), {}, false},
        {"compress", "MODE", "glTF compression", Kind::Choice, FIELD(s.exporter.compress), {"draco", "meshopt", "none"}},
        {"geometry", "KIND", "glTF geometry (ribbons: flat triangle strips, for engines that draw no lines)", Kind::Choice, FIELD(s.exporter.geometry), {"lines", "ribbons"}},
        {"position-bits", "N", "position quantisation bits (draco, meshopt)", Kind::Int, FIELD(s.exporter.positionBits)},
        {"ribbon-width", "X", "ribbon width, in output pixels", Kind::Float, FIELD(s.exporter.ribbonWidth)},
        {"half", "", "store the VDB grids as half floats", Kind::Flag, FIELD(s.exporter.halfFloat), {}, true},
        {"no-glb", "", "do not write <stem>.glb", Kind::Flag, FIELD(s.exporter.glb), {}, false},
        {"no-vdb", "", "do not write <stem>.vdb", Kind::Flag, FIELD(s.exporter.vdb), {}, false},
        {"no-preview", "", "do not write the preview image", Kind::Flag, FIELD(s.preview.enabled), {}, false},
        {"preview-format", "EXT", "preview file format", Kind::Choice, FIELD(s.preview.format), {"png", "exr"}},
        {"background", "R,G,B[,A]", "preview background, linear (alpha 0: transparent)", Kind::Color, FIELD(s.preview.background)},
        {"view", "AZ,EL", "preview view angles in degrees (0,0: front)", Kind::Text, nullptr},
        {"max-memory", "GIB", "refuse runs estimated to need more memory than this", Kind::Double, FIELD(s.maxMemoryGiB)},
        {"verbose", "", "print the effective options as a reproducing command line", Kind::Flag, FIELD(s.verbose), {}, true},
        {"quiet", "", "no progress lines", Kind::Flag, FIELD(s.quiet), {}, true},
    };
    return t;
}
#undef FIELD

std::string fmtFloat(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    return buf;
}

bool parseDouble(const std::string& t, double& v) {
    if (t.empty()) return false;
    char* end = nullptr;
    v = std::strtod(t.c_str(), &end);
    return end == t.c_str() + t.size() && std::isfinite(v);
}

bool parseList(const std::string& t, int minN, int maxN, std::vector<double>& out) {
    out.clear();
    std::stringstream ss(t);
    std::string item;
    while (std::getline(ss, item, ',')) {
        double v;
        if (!parseDouble(item, v)) return false;
        out.push_back(v);
    }
    return int(out.size()) >= minN && int(out.size()) <= maxN && t.back() != ',';
}

std::string valueText(const Settings& cs, const Option& o) {
    Settings& s = const_cast<Settings&>(cs);
    switch (o.kind) {
    case Kind::Int: return std::to_string(field<int>(s, o));
    case Kind::UInt64: return std::to_string(field<uint64_t>(s, o));
    case Kind::Float: return fmtFloat(field<float>(s, o));
    case Kind::Double: return fmtFloat(field<double>(s, o));
    case Kind::Flag: return field<bool>(s, o) == o.flagValue ? "on" : "off";
    case Kind::Vec3: {
        glm::vec3 v = field<glm::vec3>(s, o);
        return fmtFloat(v.x) + "," + fmtFloat(v.y) + "," + fmtFloat(v.z);
    }
    case Kind::Color: {
        glm::vec4 v = field<glm::vec4>(s, o);
        return fmtFloat(v.x) + "," + fmtFloat(v.y) + "," + fmtFloat(v.z) + "," + fmtFloat(v.w);
    }
    case Kind::Choice:
        if (std::string(o.name) == "preview-format") return s.preview.format;
        return o.choices[size_t(field<int>(s, o))];  // enums are int-sized, first choice = 0
    case Kind::Text:
        return fmtFloat(s.preview.azimuth) + "," + fmtFloat(s.preview.elevation);  // --view
    }
    return "";
}

std::string setValue(Settings& s, const Option& o, const std::string& v) {
    const std::string bad = "bad value '" + v + "' for --" + o.name + ": expected ";
    double d;
    std::vector<double> list;
    switch (o.kind) {
    case Kind::Int: {
        int x;
        auto r = std::from_chars(v.data(), v.data() + v.size(), x);
        if (r.ec != std::errc() || r.ptr != v.data() + v.size()) return bad + "a whole number";
        field<int>(s, o) = x;
        return "";
    }
    case Kind::UInt64: {
        uint64_t x;
        auto r = std::from_chars(v.data(), v.data() + v.size(), x);
        if (r.ec != std::errc() || r.ptr != v.data() + v.size()) return bad + "a whole number >= 0";
        field<uint64_t>(s, o) = x;
        return "";
    }
    case Kind::Float:
        if (!parseDouble(v, d)) return bad + "a number";
        field<float>(s, o) = float(d);
        return "";
    case Kind::Double:
        if (!parseDouble(v, d)) return bad + "a number";
        field<double>(s, o) = d;
        return "";
    case Kind::Vec3:
        if (!parseList(v, 3, 3, list)) return bad + "three numbers x,y,z";
        field<glm::vec3>(s, o) = glm::vec3(list[0], list[1], list[2]);
        return "";
    case Kind::Color:
        if (!parseList(v, 3, 4, list)) return bad + "r,g,b or r,g,b,a";
        field<glm::vec4>(s, o) = glm::vec4(list[0], list[1], list[2], list.size() == 4 ? list[3] : 1.0);
        return "";
    case Kind::Choice:
        for (size_t i = 0; i < o.choices.size(); ++i)
            if (v == o.choices[i]) {
                if (std::string(o.name) == "preview-format") s.preview.format = v;
                else field<int>(s, o) = int(i);
                return "";
            }
        {
            std::string c;
            for (auto& ch : o.choices) c += (c.empty() ? "" : ", ") + ch;
            return bad + "one of " + c;
        }
    case Kind::Text:  // --view AZ,EL
        if (!parseList(v, 2, 2, list)) return bad + "two angles az,el in degrees";
        s.preview.azimuth = float(list[0]);
        s.preview.elevation = float(list[1]);
        return "";
    case Kind::Flag: break;
    }
    return "internal: unhandled option kind";
}

}  // namespace

Settings parseArgs(int argc, char** argv, bool& wantHelp, bool& wantVersion) {
    Settings s;
    wantHelp = wantVersion = false;
    bool haveInput = false;
    for (int i = 1; i < argc; ++i) {
        std::string a = argv[i];
        if (a == "-h" || a == "--help") { wantHelp = true; return s; }
        if (a == "--version") { wantVersion = true; return s; }
        if (a == "-q") a = "--quiet";
        if (a == "-v") a = "--verbose";
        if (a == "-o" || a == "--out") {
            if (i + 1 >= argc) throw Error(Phase::Usage, a + " needs a folder");
            s.outDir = argv[++i];
            continue;
        }
        if (a.size() > 1 && a[0] == '-' && !(a.size() > 2 && a[1] == '-'))
            throw Error(Phase::Usage, "unknown option '" + a + "' (see felt --help)");
        if (a.rfind("--", 0) == 0) {
            std::string name = a.substr(2), value;
            bool inlineValue = false;
            if (auto eq = name.find('='); eq != std::string::npos) {
                value = name.substr(eq + 1);
                name = name.substr(0, eq);
                inlineValue = true;
            }
            if (name == "out") { s.outDir = value; continue; }
            const Option* opt = nullptr;
            for (const Option& o : table())
                if (name == o.name) opt = &o;
            if (!opt) throw Error(Phase::Usage, "unknown option '--" + name + "' (see felt --help)");
            if (opt->kind == Kind::Flag) {
                if (inlineValue) throw Error(Phase::Usage, "--" + name + " takes no value");
                field<bool>(s, *opt) = opt->flagValue;
                continue;
            }
            if (!inlineValue) {
                if (i + 1 >= argc) throw Error(Phase::Usage, "--" + name + " needs a value " + opt->metavar);
                value = argv[++i];
            }
            std::string err = setValue(s, *opt, value);
            if (!err.empty()) throw Error(Phase::Usage, err);
            continue;
        }
        if (haveInput) throw Error(Phase::Usage, "more than one input image ('" + s.input + "', '" + a + "')");
        s.input = a;
        haveInput = true;
    }
    if (!haveInput) throw Error(Phase::Usage, "no input image (usage: felt INPUT -o DIR [options]; see felt --help)");
    return s;
}

std::string helpText() {
    const Settings d;
    std::string out =
        "felt " + std::string(kVersion) + ": turn an image into a 3D felt object (O'Donovan and Mould, NPAR 2006)\n\n"
        "usage: felt INPUT -o DIR [options]\n\n"
        "Reads INPUT (any format OpenImageIO reads) and writes into DIR, named after INPUT's stem:\n"
        "  <stem>.glb   the fibers as glTF 2.0 lines with baked self-shadowed lighting\n"
        "  <stem>.vdb   the shadow grid: 'density' and 'transmittance' OpenVDB float grids\n"
        "  <stem>.png   a preview of the felt at the output resolution\n"
        "  <stem>.json  a report of what was made\n\n"
        "options (default in brackets):\n"
        "  -o, --out DIR          output folder [.]\n";
    for (const Option& o : table()) {
        std::string left = std::string("  --").append(o.name);  // append: see OutputSet::add on GCC 12
        if (o.metavar[0]) left.append(" ").append(o.metavar);
        if (left.size() < 25) left.resize(25, ' ');
        else left += "\n" + std::string(25, ' ');
        std::string h = o.help;
        if (o.kind == Kind::Choice) {
            std::string c;
            for (auto& ch : o.choices) c += (c.empty() ? "" : ", ") + ch;
            h += ": " + c;
        }
        if (o.kind != Kind::Flag) h += " [" + valueText(d, o) + "]";
        out += left + h + "\n";
    }
    out += "  -q, -v                 short for --quiet, --verbose\n"
           "  -h, --help             this text\n"
           "      --version          print the version\n";
    return out;
}

std::string commandLine(const Settings& s) {
    std::string out = "felt " + s.input + " -o " + s.outDir;
    for (const Option& o : table()) {
        if (o.kind == Kind::Flag) {
            if (field<bool>(const_cast<Settings&>(s), o) == o.flagValue && std::string(o.name) != "verbose")
                out += std::string(" --") + o.name;
        } else {
            out += std::string(" --") + o.name + " " + valueText(s, o);
        }
    }
    return out;
}

std::vector<std::pair<std::string, std::string>> settingsList(const Settings& s) {
    std::vector<std::pair<std::string, std::string>> out;
    for (const Option& o : table())
        if (std::string(o.name) != "verbose" && std::string(o.name) != "quiet") out.emplace_back(o.name, valueText(s, o));
    return out;
}

}  // namespace felt
