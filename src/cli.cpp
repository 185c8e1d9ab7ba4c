// The command line: parse, help and the --verbose echo, all printed from the option table
// (settings.cpp) and the default Settings, so they cannot disagree with the code.
#include "cli.h"

#include <cstdio>
#include <filesystem>

namespace fs = std::filesystem;

namespace felt {

using Kind = OptionKind;

namespace {

// -o DIR, or -o NAME.glb (as gltfpack and gltf-transform take it): the glb there, the other outputs
// beside it with its stem. A folder that exists is a folder whatever its name.
void setOut(Settings& s, const std::string& v) {
    if (v.empty()) throw Error(Phase::Usage, "-o needs a folder or a NAME.glb");
    std::string ext = fs::path(v).extension().string();
    for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
    std::error_code ec;
    if (ext == ".glb" && !fs::is_directory(v, ec) && !fs::path(v).stem().empty()) {
        const fs::path parent = fs::path(v).parent_path();
        s.outDir = parent.empty() ? "." : parent.string();
        s.outStem = fs::path(v).stem().string();
    } else {
        s.outDir = v;
        s.outStem.clear();
    }
}

}  // namespace

Settings parseArgs(int argc, char** argv, bool& wantHelp, bool& wantVersion) {
    // The CLI's default look is felt's own; --style paper gives the paper's configuration exactly. The
    // style is applied before every other option wherever it stands, so options change the style's values.
    Settings s;
    std::string style = "picture";
    int styles = 0;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--style" && i + 1 < argc) style = argv[++i], ++styles;
        else if (a.rfind("--style=", 0) == 0) style = a.substr(8), ++styles;
    }
    if (styles > 1) throw Error(Phase::Usage, "--style given more than once");
    if (std::string err = applyStyle(s, style); !err.empty()) throw Error(Phase::Usage, "--style: " + err);
    wantHelp = wantVersion = false;
    bool haveInput = false;
    auto setInput = [&](const std::string& in) {
        if (haveInput) throw Error(Phase::Usage, "more than one input image ('" + s.input + "', '" + in + "')");
        if (in.empty()) throw Error(Phase::Usage, "-i needs an input image");
        s.input = in;
        haveInput = true;
    };
    for (int i = 1; i < argc; ++i) {
        std::string a = argv[i];
        if (a == "-h" || a == "--help") { wantHelp = true; return s; }
        if (a == "--version") { wantVersion = true; return s; }
        if (a == "-q") a = "--quiet";
        if (a == "-v") a = "--verbose";
        if (a == "-o" || a == "--out") {
            if (i + 1 >= argc) throw Error(Phase::Usage, a + " needs a folder or a NAME.glb");
            setOut(s, argv[++i]);
            continue;
        }
        if (a == "-i" || a == "--input") {
            if (i + 1 >= argc) throw Error(Phase::Usage, a + " needs an input image");
            setInput(argv[++i]);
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
            if (name == "out") { setOut(s, value); continue; }
            if (name == "input") { setInput(value); continue; }
            const Option* opt = nullptr;
            for (const Option& o : optionTable())
                if (name == o.name) opt = &o;
            if (!opt) throw Error(Phase::Usage, "unknown option '--" + name + "' (see felt --help)");
            if (opt->kind == Kind::Flag) {
                if (inlineValue) throw Error(Phase::Usage, "--" + name + " takes no value");
                setOption(s, *opt, "");
                continue;
            }
            if (!inlineValue) {
                if (i + 1 >= argc) throw Error(Phase::Usage, "--" + name + " needs a value " + opt->metavar);
                value = argv[++i];
            }
            if (opt->kind == Kind::Style) continue;  // applied first, above
            std::string err = setOption(s, *opt, value);
            if (!err.empty()) throw Error(Phase::Usage, err);
            continue;
        }
        setInput(a);
    }
    if (!haveInput && s.tiles.merge.empty()) throw Error(Phase::Usage, "no input image (usage: felt INPUT -o DIR [options]; see felt --help)");
    if (haveInput && !s.tiles.merge.empty()) throw Error(Phase::Usage, "--merge DIR takes no input: it merges the tiles DIR's plan names");
    return s;
}

std::string helpText() {
    Settings d;
    applyStyle(d, "picture");
    std::string out =
        "felt " + std::string(kVersion) + ": turn an image into a 3D felt object (O'Donovan and Mould, NPAR 2006)\n\n"
        "usage: felt INPUT -o DIR [options]\n"
        "       felt INPUT -o NAME.glb [options]\n\n"
        "Reads INPUT (any format OpenImageIO reads; where it is transparent no strand grows, where partly\n"
        "transparent fewer do) and writes into DIR (made if missing), named after INPUT's stem, or beside\n"
        "NAME.glb with its stem:\n"
        "  <stem>.glb   the fibers as glTF 2.0 lines with baked self-shadowed lighting\n"
        "  <stem>.vdb   the shadow grid: 'density' and 'transmittance' OpenVDB float grids\n"
        "  <stem>.png   a preview of the felt at the output resolution, framing the part that grew\n"
        "  <stem>.json  a report of what was made\n"
        "  <stem>.usda  with --usd: the strands as USD linear BasisCurves (a groom), the core, the .vdb's volume\n\n"
        "which output for which client (docs/engines.md; unity and unreal from their documentation, not tested here):\n"
        "  web viewers (three.js, model-viewer)        take --target web: Draco lines, the preview's light baked\n"
        "  game engines (Babylon.js, Godot 3, Unity    take --target engine (or babylon, godot, unity, unreal):\n"
        "  glTFast, Unreal's triangles-only importer)  shells, hashed (alphaMode MASK: any draw order), light baked\n"
        "  engines that relight                        add --material lit: the wool's colour, KHR_materials_sheen\n"
        "  Blender; archives                           take --target blender: ribbons; --target archive: lines\n"
        "  hair systems (Unreal grooms, Houdini,       add --usd: <stem>.usda, the .glb's strands as BasisCurves\n"
        "  Omniverse, Blender 4 hair curves)           with GroomAPI, widths, displayColor and displayOpacity\n\n"
        "options (default in brackets):\n"
        "  -i, --input FILE       the input image (or give it without -i)\n"
        "  -o, --out DIR          output folder, or NAME.glb: the glb's path, the other outputs beside it [.]\n";
    for (const Option& o : optionTable()) {
        std::string left = std::string("  --").append(o.name);  // append: see hiddenBeside (util.cpp) on GCC 12
        if (o.metavar[0]) left.append(" ").append(o.metavar);
        if (left.size() < 25) left.resize(25, ' ');
        else left += "\n" + std::string(25, ' ');
        std::string h = o.help;
        if (o.kind == Kind::Choice) {
            std::string c;
            for (auto& ch : o.choices) c += (c.empty() ? "" : ", ") + ch;
            h += ": " + c;
        }
        if (o.ref && o.ref(d) == &d.maxMemoryGiB) {
            // The default limit is this machine's: say what it is here (before the default, which ends
            // every line that takes a value).
            char b[64];
            std::snprintf(b, sizeof b, " (here %.1f GiB)", memoryLimitGiB(d));
            h += b;
        }
        if (o.kind != Kind::Flag) h += " [" + (optionValue(d, o).empty() ? std::string("none") : optionValue(d, o)) + "]";
        out += left + h + "\n";
    }
    out += "\nstyles (--style NAME sets every fibre, shadow and light option first, wherever it stands; other options change them):\n";
    for (const std::string& n : styleNames()) {
        std::string left = "  " + n;
        left.resize(std::max<size_t>(left.size() + 1, 25), ' ');
        out += left + styleHelp(n) + (n == "picture" ? " [default]" : "") + "\n";
    }
    out += "\n  -q, -v                 short for --quiet, --verbose\n"
           "  -h, --help             this text\n"
           "      --version          print the version\n";
    return out;
}

std::string commandLine(const Settings& s) {
    const std::string out0 = s.outStem.empty() ? s.outDir : (fs::path(s.outDir) / (s.outStem + ".glb")).string();
    // An input that looks like an option is given with -i.
    std::string out = "felt " + std::string(s.input.rfind('-', 0) == 0 ? "-i " : "") + s.input + " -o " + out0;
    for (const Option& o : optionTable()) {
        if (isTileOption(o) && ((std::string(o.name) == "tiles" && s.tiles.grid.x == 0) || (std::string(o.name) == "tile" && s.tiles.index < 0)))
            continue;  // not cut into tiles
        if (o.kind == Kind::Flag) {
            if (optionValue(s, o) == "on" && std::string(o.name) != "verbose")
                out += std::string(" --") + o.name;
        } else if (o.kind == Kind::Maps) {
            for (const MapSpec& m : s.maps) out += std::string(" --") + o.name + " " + mapText(m);
        } else if (o.kind != Kind::Path || !optionValue(s, o).empty()) {
            out += std::string(" --") + o.name + " " + optionValue(s, o);
        }
    }
    return out;
}

}  // namespace felt
