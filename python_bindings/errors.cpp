// vdbslab Python module: util/Error.h. Every vdbslab::Error becomes a vdbslab.Error with the same
// one-line message (which names the file or object):
//   Error(RuntimeError)
//   +- InputError(Error, ValueError)        missing / unreadable / corrupt input
//   +- OutputError(Error, OSError)          cannot write an output
//   +- ResourceError(Error, MemoryError)    over a resource budget
//   +- EmptyResultError(Error)              nothing found (e.g. no lumen segmented)
// InterruptedError (Ctrl-C or a raising progress callback) is re-raised as the Python exception
// that caused it by PyInterrupter::run; one escaping elsewhere becomes KeyboardInterrupt.
#include "common.h"

#include <vdbslab/util/Error.h>

namespace vdbslab::python {

namespace {
// Leaked on purpose: exception types live as long as the interpreter (no destruction at exit).
PyObject* gError = nullptr;
PyObject* gInputError = nullptr;
PyObject* gOutputError = nullptr;
PyObject* gResourceError = nullptr;
PyObject* gEmptyResultError = nullptr;

PyObject* makeType(py::module_& m, const char* name, py::tuple bases, const char* doc)
{
    py::dict ns;
    ns["__module__"] = "vdbslab";
    ns["__doc__"] = doc;
    py::object type = py::module_::import("builtins").attr("type")(name, bases, ns);
    m.attr(name) = type;
    return type.release().ptr();
}
} // namespace

void bindErrors(py::module_& m)
{
    gError = makeType(m, "Error", py::make_tuple(py::handle(PyExc_RuntimeError)),
                      "Base of every error vdbslab raises; the message names the file or object.");
    const py::handle base(gError);
    gInputError = makeType(m, "InputError", py::make_tuple(base, py::handle(PyExc_ValueError)),
                           "An input file or folder is missing, unreadable, corrupt or impossible.");
    gOutputError = makeType(m, "OutputError", py::make_tuple(base, py::handle(PyExc_OSError)),
                            "An output could not be written.");
    gResourceError = makeType(m, "ResourceError", py::make_tuple(base, py::handle(PyExc_MemoryError)),
                              "A request exceeds a configured resource budget (e.g. memory_budget_gib).");
    gEmptyResultError = makeType(m, "EmptyResultError", py::make_tuple(base),
                                 "The input was valid but nothing was found (e.g. no lumen).");

    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const InputError& e) {
            PyErr_SetString(gInputError, e.what());
        } catch (const OutputError& e) {
            PyErr_SetString(gOutputError, e.what());
        } catch (const ResourceError& e) {
            PyErr_SetString(gResourceError, e.what());
        } catch (const EmptyResultError& e) {
            PyErr_SetString(gEmptyResultError, e.what());
        } catch (const InterruptedError&) {
            PyErr_SetNone(PyExc_KeyboardInterrupt);
        } catch (const Error& e) {
            PyErr_SetString(gError, e.what());
        } catch (const openvdb::Exception& e) {
            // OpenVDB's own errors (e.g. IoError from a corrupt file) as vdbslab.Error.
            PyErr_SetString(gError, e.what());
        }
    });
}

} // namespace vdbslab::python
