:- module(kb_watch,
          [ guards/6                % +Run, +Plan, +Watched, +Readings:dict, +Remembered, -Guards
          ]).
:- use_module(ops, [op(_, _, _)]).
:- use_module(library(lists), [member/2, append/2, append/3]).
:- use_module(library(apply), [foldl/4, maplist/2, maplist/3, maplist/4]).
:- use_module(library(occurs), [sub_term/2]).
:- use_module(library(yall), [(>>)/3, (>>)/4]).
:- use_module(library(pairs), [pairs_values/2, pairs_keys_values/3]).
:- use_module(library(solution_sequences), [limit/2]).
:- use_module(world, [with_model/3]).
:- use_module(sensing, [apply_strata/4]).
:- use_module(models, [comparison/4, compare_values/3, knowledge/1, fact_attribute/2]).
:- use_module(vocabulary, [vocabulary_goal/2, goal_reads/2]).
:- use_module(bounded, [bounded_msort/2]).
:- use_module(settings, [kb_setting/2]).
:- use_module(rules, []).

:- thread_local noted/1.            % Guard: a comparison noted (note/1)

/** <module> The per-step test as tests of numbers

While a step runs, the watched facts (reprise:watch/2) are decided by a
few sensor rules over a few readings. Applying those rules at every
physics step costs a call into Prolog each step; guards/6 works out
instead, once, around the readings of one step, the tests those rules
and the knowledge they use make of numbers that come from the sensors:
each comparison (`W > T + stall_margin`, `dist(P, Frame) =< Tol`, the
order msort/2 puts distances in) as an expression of the readings, with
its outcome now. While each guard keeps its outcome and the readings
that are not numbers (which fingers touch, which parts the camera sees)
stay as they were, the rules take the same path through their
conditions and knowledge, and so conclude the same facts: the monitor
tests the guards at every step (bridge/runtime/watch.py), and asks Prolog again
(reprise:look/3) only when one flips.

guards/6 applies the rules as kb_sensing:interpret/5 does (in the same
order, with the same model), with each number read from a sensor
standing as '$v'(Expression, Value): comparisons decide by Value and
note the guard; arithmetic builds the Expression and the Value; the
knowledge a rule uses is interpreted here clause by clause. Where the
rules do with such a number anything else (round it, unify it with a
constant, sort by it other than msort/2, give it to a predicate, or
conclude a watched fact that holds it), no guard can say when the
outcome changes: guards/6 gives `none`, and the per-step test stays in
Prolog. It is never wrong, only slower; and what would take it more than
max_guard_inferences gives `none` too, never an error the rules would not
meet themselves.

An expression is a number, a reading `[r, Sensor|Path]` (`[r,
gripper_width]`, `[r, arm_position, 0]`, `[r, parts, cube1, 1]`: the
part's x; 1-4 are x, y, z and tilt) or `[Op|Args]` with Op one of
+ - * / ** sqrt abs min max (and - with one argument).
*/

%   knowledge_depth(-N): knowledge is followed clause by clause at most N
%   deep (a knowing_that that asks another, and so on): the built-in
%   knowledge goes two deep; a chain deeper than this is most likely a
%   recursion, which the guards could follow only at length: past it the
%   per-step test stays in Prolog.
knowledge_depth(16).

%   exact_integers(-N): integers up to N in magnitude are floats exactly
%   (2^53, IEEE double precision): a number beside a sensor's is compared
%   and computed with as a float, in Prolog as in bridge/runtime/watch.py.
exact_integers(9007199254740992).

% (Both are put in where they are used as the clauses are compiled: the
% guards of a look are made within max_guard_inferences, and a look's
% inferences are metered.)
goal_expansion(knowledge_depth(N), N = V) :- knowledge_depth(V).
goal_expansion(exact_integers(N), N = V) :- exact_integers(V).

%!  guards(+Run, +Plan, +Watched:list, +Readings:dict, +Remembered:list, -Guards) is det.
%
%   Guards is `none`, or a dict with `guards`, a list of [Op, Left,
%   Right, Outcome] (Outcome 1 or 0), and for each of `touching` and
%   `parts` that Readings has, the finger names or part names (in order)
%   that must stay the same. Plan and Remembered are as for
%   kb_sensing:interpret/5; Watched the attributes whose facts must not
%   change.
guards(Run, Plan, Watched, Readings, Remembered, Guards) :-
    symbolic_readings(Readings, Terms),
    retractall(noted(_)),
    kb_setting(max_guard_inferences, Budget),
    b_setval(reprise_limited, false),     % this limit is ours (kb_sandbox's hook leaves it)
    catch(( call_with_inference_limit(
                symbolic_interpret(Run, Plan, Terms, Remembered, Facts), Budget, Ended),
            (   Ended == inference_limit_exceeded
            ->  Outcome = none              % too costly to follow
            ;   member(F, Facts), fact_attribute(F, A), memberchk(A, Watched), has_value(F)
            ->  Outcome = none              % a watched fact holds a sensor's number
            ;   Outcome = found
            ) ),
          Error,
          not_compilable(Error, Outcome)),
    findall(G, retract(noted(G)), Found),
    (   Outcome == found
    ->  sort(Found, Tests),
        findall(K-V, ( member(K, [touching, parts]), get_dict(K, Readings, V0),
                       shape(K, V0, V) ),
                Shapes),
        dict_pairs(Guards, _, [guards-Tests|Shapes])
    ;   Guards = none
    ).

% What cannot be followed gives no guards; limits and other errors the
% rules would meet anyway (reprise:look/3 meets them) go on up.
not_compilable(not_compilable(_), none) :- !.
not_compilable(error(type_error(evaluable, _), _), none) :- !.
not_compilable(error(evaluation_error(_), _), none) :- !.
not_compilable(Error, _) :-
    throw(Error).

shape(touching, Names, Names).
shape(parts, Poses, Names) :-               % as readings_terms/2 takes them
    findall(N, member([N, _, _, _, _], Poses), Names).

has_value(T) :-
    sub_term(S, T), nonvar(S), S = '$v'(_, _), !.

no_value(T) :-
    (   has_value(T) -> throw(not_compilable(T)) ; true ).

% ---------------------------------------------------------------------
% Readings with their numbers as '$v'(Expression, Value)
% ---------------------------------------------------------------------

symbolic_readings(R, Terms) :-
    findall(finger_touch(F),
            ( get_dict(touching, R, Names), member(S, Names), atom_string(F, S) ),
            Touch),
    findall(T, ( member(K, [gripper_width, gripper_target]), get_dict(K, R, W),
                 T =.. [K, '$v'([r, K], W)] ),
            Widths),
    findall(arm_position(xyz(X, Y, Z)),
            ( get_dict(arm_position, R, Xyz),
              maplist(numbered([r, arm_position]), [0, 1, 2], Xyz, [X, Y, Z]) ),
            Arm),
    findall(part_pose(P, xyz(X, Y, Z), Tilt),
            ( get_dict(parts, R, Poses), member([N|Pose], Poses), atom_string(P, N),
              maplist(numbered([r, parts, N]), [1, 2, 3, 4], Pose, [X, Y, Z, Tilt]) ),
            Parts),
    append([Touch, Widths, Arm, Parts], Terms).

numbered(Path, I, V, '$v'(Slot, V)) :-
    append(Path, [I], Slot).

% ---------------------------------------------------------------------
% The rules, as kb_sensing:interpret/5 applies them
% ---------------------------------------------------------------------

% The model holds each fact as Fact-Shape, Shape the fact with its sensor
% numbers as variables: what a pattern is matched against first.
symbolic_interpret(Run, Plan, Readings0, Remembered, Facts) :-
    append(Readings0, Remembered, Readings1),
    maplist(shaped, Readings1, Readings),
    kb_setting(max_facts_per_rule, Max),
    apply_strata(apply_rule(Run, Readings, Max), Plan, []-Readings, Concluded-_),
    keysort(Concluded, Sorted),
    pairs_values(Sorted, Facts).

shaped(F, F-S) :- value_free(F, S, shape).

% As kb_sensing's apply_sensor_rule/6: Concluded-Known, Known made again
% only when a fact was concluded.
apply_rule(Run, Readings, Max, rule(Pos, _, _, Data, Conclusion, _), C0-Known, C-Known1) :-
    Max1 is Max + 1,
    findall(Conclusion, limit(Max1, with_model(Run, Known, conditions(Data))), Cs),
    (   length(Cs, N), N > Max -> throw(not_compilable(max_facts_per_rule)) ; true ),
    foldl(add_new(Pos), Cs, C0, C),
    (   C == C0
    ->  Known1 = Known
    ;   pairs_values(C, Facts),
        maplist(shaped, Facts, Shaped),
        append(Readings, Shaped, Known1)
    ).

% As kb_sensing's add_new/4; two facts that differ only in numbers that
% are equal now are one fact now, and may not be later.
add_new(Pos, F, C0, C) :-
    (   memberchk(_-F, C0)
    ->  C = C0
    ;   has_value(F), value_free(F, V, value), member(_-G, C0), value_free(G, V, value)
    ->  throw(not_compilable(F))
    ;   C = [Pos-F|C0]
    ).

% T with each sensor number as its value now (value), or as a variable (shape).
value_free(T, T, _) :- var(T), !.
value_free('$v'(_, V), X, How) :- !, ( How == value -> X = V ; true ).
value_free(T, T, _) :- atomic(T), !.
value_free(T, F, How) :-
    T =.. [N|As],
    maplist([A, B]>>value_free(A, B, How), As, Bs),
    F =.. [N|Bs].

% As kb_models:condition/1.
conditions([]).
conditions([C|Cs]) :-
    condition(C),
    conditions(Cs).

condition(C) :-
    var(C), !,
    fail.
condition(not C) :- !,
    \+ condition(C).
condition(V is E) :- !,
    value(E, V0),
    bind(V, V0).
condition(C) :-
    comparison(C, Op, A, B), !,
    value(A, VA),
    value(B, VB),
    test(Op, VA, VB).
condition(C) :-
    C = (_ = _), !,
    holds(C).
condition(C) :-
    vocabulary_goal(C, Goal), !,
    body(Goal, 0).
condition(C) :-
    knowledge(C), !,
    knowing_that(C, 0).
condition(C) :-
    holds(C).

holds(F) :-
    b_getval(reprise_model, model(_, Facts)),
    member(G-Shape, Facts),
    \+ F \= Shape,                  % the same but for numbers from sensors
    match(F, G).

% F = G as unification, where a number from a sensor may only meet a
% variable (or the same expression).
match(F, G) :- var(F), !, F = G.
match(F, G) :- var(G), !, G = F.
match(F, G) :- ( F = '$v'(_, _) ; G = '$v'(_, _) ), !,
    (   F == G -> true ; throw(not_compilable(match(F, G))) ).
match(F, G) :- atomic(F), !, F == G.
match(F, G) :-
    compound(G),
    compound_name_arity(F, N, A),
    compound_name_arity(G, N, A),
    match_args(1, A, F, G).

match_args(I, A, _, _) :- I > A, !.
match_args(I, A, F, G) :-
    arg(I, F, FI), arg(I, G, GI),
    match(FI, GI),
    I1 is I + 1,
    match_args(I1, A, F, G).

bind(V, V0) :- var(V), !, V = V0.
bind(V, V0) :- number(V), number(V0), !, V = V0.
bind(V, V0) :- throw(not_compilable(V = V0)).

% As kb_world:value/2.
value(E, _) :- var(E), !, fail.
value(V, V) :- V = '$v'(_, _), !.
value(N, N) :- number(N), !.
value(dist(A, B), D) :- !, dist(A, B, D).
value(Name, V) :- atom(Name), !, kb_world:value(Name, V).  % a setting, or the run's robot's
value(abs(E), V) :- !, value(E, V0), eval(abs(V0), V).
value(round(E), V) :- !, value(E, V0), no_value(V0), V is round(V0).
value(min(A, B), V) :- !, value(A, VA), value(B, VB), eval(min(VA, VB), V).
value(max(A, B), V) :- !, value(A, VA), value(B, VB), eval(max(VA, VB), V).
value(E, V) :-
    compound(E),
    E =.. [Op, A, B],
    memberchk(Op, [+, -, *, /]), !,
    value(A, VA), value(B, VB),
    F =.. [Op, VA, VB],
    eval(F, V).

% Prolog arithmetic (is/2, comparisons in knowledge).
arith(E, _) :- var(E), !, throw(not_compilable(unbound)).
arith(V, V) :- V = '$v'(_, _), !.
arith(N, N) :- number(N), !.
arith(E, V) :-
    compound(E),
    compound_name_arity(E, Op, N),
    operation(Op, N), !,
    E =.. [Op|As],
    maplist(arith, As, Vs),
    F =.. [Op|Vs],
    eval(F, V).
arith(E, V) :-                  % any other evaluable, of no sensor number (pi, cot(1))
    \+ has_value(E), !,
    V is E.
arith(E, _) :-
    throw(not_compilable(E)).

% The operations bridge/runtime/watch.py evaluates the same way.
operation(+, 2). operation(-, 2). operation(*, 2). operation(/, 2).
operation(**, 2). operation(min, 2). operation(max, 2).
operation(-, 1). operation(abs, 1). operation(sqrt, 1).

% F applied to values: a number when none is from a sensor.
eval(F, V) :-
    compound_name_arguments(F, Op, Args),
    eval(Args, Op, F, V).

eval([A], Op, F, V) :-
    (   number(A)
    ->  V is F
    ;   value_of(A, X), G =.. [Op, X], XV is G,
        expression(A, E),
        V = '$v'([Op, E], XV)
    ).
eval([A, B], Op, F, V) :-
    (   number(A), number(B)
    ->  V is F
    ;   memberchk(Op, [min, max]), ( integer(A) ; integer(B) )
    ->  throw(not_compilable(F))        % an integer or a float, as the values fall
    ;   value_of(A, XA), value_of(B, XB), G =.. [Op, XA, XB], XV is G,
        expression(A, EA), expression(B, EB),
        maplist(exact_as_float, [EA, EB]),
        V = '$v'([Op, EA, EB], XV)
    ).

% A number beside a sensor's is compared and computed with as a float (as
% SWI-Prolog and Python both do): an integer past 2^53 is not one exactly.
exact_as_float(E) :-
    (   integer(E), exact_integers(Max), abs(E) > Max -> throw(not_compilable(E)) ; true ).

value_of('$v'(_, X), X) :- !.
value_of(X, X).

expression('$v'(E, _), E) :- !.
expression(X, X).

% A comparison: decided by the values; noted when a side is from a sensor.
test(Op, A, B) :-
    value_of(A, XA),
    value_of(B, XB),
    (   compare_values(Op, XA, XB) -> Outcome = 1 ; Outcome = 0 ),
    (   ( A = '$v'(_, _) ; B = '$v'(_, _) )
    ->  expression(A, EA), expression(B, EB),
        maplist(exact_as_float, [EA, EB]),
        note([Op, EA, EB, Outcome])
    ;   true
    ),
    Outcome == 1.

% Noted where backtracking does not undo it: the guards of the paths not
% taken count too.
note(Guard) :-
    Guard = [_, Left, Right, _],
    kb_setting(max_guard_size, Max),
    (   size_left(Left, Max, L1), size_left(Right, L1, L2), L2 >= 0
    ->  true
    ;   throw(not_compilable(too_large))
    ),
    assertz(noted(Guard)).

% The nodes of an expression (its tree: shared parts as often as they
% occur), counted down from Left0, stopping below 0.
size_left(_, Left, Left) :- Left < 0, !.
size_left([r|_], Left0, Left) :- !, Left is Left0 - 1.
size_left([_|Args], Left0, Left) :- !,
    Left1 is Left0 - 1,
    foldl(size_left, Args, Left1, Left).
size_left(_, Left0, Left) :- Left is Left0 - 1.

% As kb_world:position/2 and dist/3.
position(P, Pos) :-
    \+ has_value(P), !,
    kb_world:position(P, Pos0),
    match(Pos, Pos0).
position(xyz(X, Y, Z), Pos) :- !,
    match(Pos, xyz(X, Y, Z)).
position(A + B, Pos) :- !,
    position(A, xyz(X1, Y1, Z1)),
    position(B, xyz(X2, Y2, Z2)),
    eval(X1 + X2, X), eval(Y1 + Y2, Y), eval(Z1 + Z2, Z),
    match(Pos, xyz(X, Y, Z)).
position(A - B, Pos) :- !,
    position(A, xyz(X1, Y1, Z1)),
    position(B, xyz(X2, Y2, Z2)),
    eval(X1 - X2, X), eval(Y1 - Y2, Y), eval(Z1 - Z2, Z),
    match(Pos, xyz(X, Y, Z)).
position(P, _) :-
    throw(not_compilable(position(P))).

dist(P1, P2, D) :-
    position(P1, xyz(X1, Y1, Z1)),
    position(P2, xyz(X2, Y2, Z2)),
    arith(sqrt((X1-X2)**2 + (Y1-Y2)**2 + (Z1-Z2)**2), D).

% ---------------------------------------------------------------------
% Knowledge, clause by clause
% ---------------------------------------------------------------------

knowing_that(_, Depth) :-
    knowledge_depth(Max), Depth > Max, !,
    throw(not_compilable(depth)).
knowing_that(K, Depth) :-
    D1 is Depth + 1,
    (   callable(K) -> functor(K, N, A), functor(Head, N, A) ; true ),  % its clauses only
    clause(kb_rules:knowing_that(Head), Body),
    match(Head, K),
    (   cut_at(Body, Before, After)
    ->  body(Before, D1), !, body(After, D1)
    ;   body(Body, D1)
    ).

% Body is Before, !, After (a cut in the clause's own conjunction).
cut_at(Body, true, After) :-
    nonvar(Body), Body = (C, After), C == !, !.
cut_at(Body, true, true) :-
    Body == !, !.
cut_at(Body, (A, Before), After) :-
    nonvar(Body), Body = (A, B),
    cut_at(B, Before, After).

body(G, _) :- var(G), !, throw(not_compilable(unbound_goal)).
body(true, _) :- !.
body((A, B), D) :- !, body(A, D), body(B, D).
body((C -> T ; E), D) :- !, ( body(C, D) -> body(T, D) ; body(E, D) ).
body((C *-> T ; E), D) :- !, ( body(C, D) *-> body(T, D) ; body(E, D) ).
body((A ; B), D) :- !, ( body(A, D) ; body(B, D) ).
body((C -> T), D) :- !, ( body(C, D) -> body(T, D) ).
body(\+ A, D) :- !, \+ body(A, D).
body(once(A), D) :- !, once(body(A, D)).
body(forall(C, A), D) :- !, \+ ( body(C, D), \+ body(A, D) ).
body(findall(T, G, L), D) :- !, findall(T, body(G, D), L0), match(L, L0).
body(!, _) :- !, throw(not_compilable(cut)).
body(system:G, D) :- !, body(G, D).
body(kb_rules:G, D) :- !, body(G, D).
body(knowing_that(K), D) :- !, knowing_that(K, D).
body(kb_world:holds(F), _) :- !, holds(F).
body(kb_world:value(E, V), _) :- !, value(E, V0), bind(V, V0).
body(kb_world:position(P, Pos), _) :- !, position(P, Pos).
body(kb_world:dist(A, B, D), _) :- !, dist(A, B, D0), bind(D, D0).
body(kb_vocabulary:bounded_msort(L, S), _) :- !, msort_values(L, S0), match(S, S0).
body(V is E, _) :- !, arith(E, V0), bind(V, V0).
body(G, _) :-
    comparison(G, Op, A, B), !,
    arith(A, VA), arith(B, VB),
    test(Op, VA, VB).
body(G, _) :-                 % anything else: without sensor numbers, reading no model
    (   has_value(G) -> throw(not_compilable(G)) ; true ),
    (   goal_reads(G, []), \+ stored_models(G) -> true ; throw(not_compilable(G)) ),
    call(G).

% A goal that reads a run's models as stored (in_model/2), not the model
% interpreted: the guards cannot know when those change.
stored_models(kb_models:in_model(_, _)).

% msort/2 of numbers or Key-Value pairs whose keys may be sensor numbers
% (the distances to each frame, say): sorted by the values now; the
% order stays while each key keeps its place against the next.
msort_values(L, Sorted) :-
    must_be_list(L),
    maplist(sort_key, L, Keyed),
    pairs_keys_values(Keyed, Keys, _),
    bounded_msort(Keys, _),                      % the same limits
    msort(Keyed, SortedKeyed),
    pairs_values(SortedKeyed, Sorted),
    order_guards(Sorted).

must_be_list(L) :-
    (   is_list(L) -> true ; throw(not_compilable(msort(L))) ).

% Key: the element as msort/2 would compare it now.
sort_key(E, K-E) :-
    (   E = K0-V -> no_value(V), value_of(K0, KX), K = KX-V
    ;   value_of(E, K)
    ),
    no_value(K).

% Two neighbours are in order by their values only when both are numbers,
% or both pairs with numbers for keys; otherwise standard order puts them
% by their kinds (a number before a pair), whatever the values.
order_guards([]).
order_guards([_]) :- !.
order_guards([A, B|T]) :-
    (   sort_number(A, EA, XA, Kind), sort_number(B, EB, XB, Kind),
        ( EA = '$v'(_, _) ; EB = '$v'(_, _) )
    ->  (   XA =:= XB                   % a tie: standard order looks at more than
        ->  throw(not_compilable(tie))  % the value (-0.0 before 0.0, 1.0 before 1)
        ;   test(<, EA, EB)
        )
    ;   true
    ),
    order_guards([B|T]).

% E is a number (Kind bare) or a pair with a number for its key (Kind pair).
sort_number(E, K, X, Kind) :-
    (   nonvar(E), E = K-_ -> Kind = pair ; K = E, Kind = bare ),
    value_of(K, X),
    number(X).
