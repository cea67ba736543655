// vdbslab: the command-line tool. Each subcommand lives in its own cmd_<name>.cpp.
#include "CliCommon.h"

#include <vdbslab/Version.h>
#include <vdbslab/util/Error.h>

#include <openvdb/openvdb.h>

#include <iostream>

using namespace vdbslab;

int main(int argc, char** argv)
{
    openvdb::initialize();
    cli::installSignalHandlers();
    cli::Context ctx;
    // Known before parsing, because the chosen subcommand runs inside parse().
    bool verbose = false;
    for (int i = 1; i < argc; ++i) verbose |= std::string(argv[i]) == "--verbose";
    cli::routeLibraryDiagnostics(verbose);

    CLI::App app{"vdbslab: sparse OpenVDB colon assets from CT and slab-based volume rendering for virtual "
                 "colonoscopy"};
    app.set_version_flag("--version", std::string(vdbslab::version()));
    app.add_flag("-q,--quiet", ctx.quiet, "No progress or informational output on stderr");
    app.add_flag("--verbose", verbose, "Also show diagnostics printed by third-party libraries (ITK, GDCM)");
    app.require_subcommand(1);
    app.footer("Exit codes: 0 ok, 2 usage, 3 bad input, 4 cannot write output, 5 over a resource budget,\n"
               "6 nothing found (e.g. empty lumen), 130 interrupted, 1 internal error.");
    for (cli::CommandFactory add :
         {&cli::addPhantomCommand, &cli::addConvertCommand, &cli::addInfoCommand, &cli::addCenterlineCommand,
          &cli::addSlabsCommand, &cli::addRenderCommand, &cli::addFlythroughCommand, &cli::addBenchCommand})
        add(app, ctx);

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int code = app.exit(e, std::cout, cli::err());
        return code == 0 ? 0 : cli::kUsage;
    } catch (const InterruptedError& e) {
        cli::err() << "vdbslab: interrupted; no output written\n";
        return cli::kInterrupted;
    } catch (const InputError& e) {
        cli::err() << "vdbslab: error: " << e.what() << '\n';
        return cli::kBadInput;
    } catch (const OutputError& e) {
        cli::err() << "vdbslab: error: " << e.what() << '\n';
        return cli::kCannotWrite;
    } catch (const ResourceError& e) {
        cli::err() << "vdbslab: error: " << e.what() << '\n';
        return cli::kOverBudget;
    } catch (const EmptyResultError& e) {
        cli::err() << "vdbslab: error: " << e.what() << '\n';
        return cli::kEmptyResult;
    } catch (const std::bad_alloc&) {
        cli::err() << "vdbslab: error: out of memory\n";
        return cli::kOverBudget;
    } catch (const std::exception& e) {
        cli::err() << "vdbslab: internal error: " << e.what() << '\n';
        return cli::kInternalError;
    }
    return ctx.exitCode;
}
