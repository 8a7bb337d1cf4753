// SPDX-License-Identifier: MIT
#pragma once
// One CHOLMOD workspace: the common object, a matrix, its factor and the solve's dense vectors,
// freed together. Shared by the fast projection and the implicit treatment; CHOLMOD's printing
// is off (the runtime never writes to stdout or stderr).

#include <cholmod.h>

namespace stab::runtime::detail {

struct CholmodWorkspace {
    cholmod_common c{};
    cholmod_sparse* a = nullptr;  ///< the matrix (upper triangle, fixed pattern)
    cholmod_factor* l = nullptr;  ///< its symbolic + numeric factor
    cholmod_dense* b = nullptr;   ///< right-hand side
    cholmod_dense* x = nullptr;   ///< solution (cholmod_solve2 workspace)
    cholmod_dense* y = nullptr;   ///< cholmod_solve2 workspace
    cholmod_dense* e = nullptr;   ///< cholmod_solve2 workspace
    CholmodWorkspace() {
        cholmod_start(&c);
        c.print = 0;
    }
    ~CholmodWorkspace() {
        cholmod_free_dense(&b, &c);
        cholmod_free_dense(&x, &c);
        cholmod_free_dense(&y, &c);
        cholmod_free_dense(&e, &c);
        cholmod_free_factor(&l, &c);
        cholmod_free_sparse(&a, &c);
        cholmod_finish(&c);
    }
    CholmodWorkspace(const CholmodWorkspace&) = delete;
    CholmodWorkspace& operator=(const CholmodWorkspace&) = delete;
};

}  // namespace stab::runtime::detail
