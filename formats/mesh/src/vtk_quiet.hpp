// SPDX-License-Identifier: MIT
#pragma once
// Keeps VTK from printing. Libraries never print (STYLE.md), but VTK readers and writers report
// failures through the global vtkOutputWindow (stderr) and then often return an empty or partial
// result. VtkMessageCapture swaps in an output window that records the messages, for the
// duration of one read or write, so that the caller can turn them into a stab::Exception.

#include <string>

class vtkObject;

namespace stab::mesh::detail {

/// While alive, every VTK message (from any object) is recorded instead of printed, the errors
/// of `watched` (if given) as well, and vtkLogger is silenced. Serialises VTK I/O in this
/// library: captures nest within a thread, other threads wait.
class VtkMessageCapture {
public:
    explicit VtkMessageCapture(vtkObject* watched = nullptr);
    ~VtkMessageCapture();
    VtkMessageCapture(const VtkMessageCapture&) = delete;
    VtkMessageCapture& operator=(const VtkMessageCapture&) = delete;

    /// Watch one more object's error and warning events.
    void watch(vtkObject* object);

    /// True when an error was reported since construction (warnings do not count).
    bool has_error() const;
    /// The first error message, stripped of VTK's file/line prefix; empty if none.
    std::string first_error() const;

private:
    struct Impl;
    Impl* m_impl;
};

}  // namespace stab::mesh::detail
